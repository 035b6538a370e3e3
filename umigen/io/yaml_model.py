"""Read a YAML (or JSON) file into a pydantic model; every failure is one line naming file and field."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from schemas.errors import InputError

Model = TypeVar("Model", bound=BaseModel)


def read_yaml_model(path: Path, model: type[Model], what: str = "file") -> Model:
    """``model`` validated from the YAML at ``path``; ``what`` names the file in a 'not found' error."""
    if not path.is_file():
        raise InputError(path, "<file>", f"{what} not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise InputError(path, "<yaml>", f"invalid YAML ({err})") from None
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None
