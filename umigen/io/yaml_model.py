"""Read a YAML (or JSON) file into a pydantic model; every failure is one line naming file and field.

A key given twice in one mapping is refused (YAML loaders keep the last one silently), naming the key
and both of its lines.
"""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from schemas.errors import InputError

Model = TypeVar("Model", bound=BaseModel)


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a mapping holding one key twice."""


class _DuplicateKeyError(yaml.YAMLError):
    """A mapping holds one key twice."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[object, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        line = key_node.start_mark.line + 1
        if key in seen:
            raise _DuplicateKeyError(f"key {key!r} given twice (lines {seen[key]} and {line})")
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def read_yaml_model(path: Path, model: type[Model], what: str = "file") -> Model:
    """``model`` validated from the YAML at ``path``; ``what`` names the file in a 'not found' error."""
    if not path.is_file():
        raise InputError(path, "<file>", f"{what} not found")
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)
    except _DuplicateKeyError as err:
        raise InputError(path, "<yaml>", str(err)) from None
    except yaml.YAMLError as err:
        raise InputError(path, "<yaml>", f"invalid YAML ({' '.join(str(err).split())})") from None
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None
