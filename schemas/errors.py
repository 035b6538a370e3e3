"""The one error type for bad input: it names the file and the field at fault."""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import ValidationError


class InputError(ValueError):
    """Invalid input, reported as one line: ``<file>: <field>: <what is wrong>``."""

    def __init__(self, file: str | Path, field: str, message: str) -> None:
        self.file = str(file)
        self.field = field
        self.message = message
        super().__init__(f"{self.file}: {field}: {message}")

    def __reduce__(self) -> tuple[type[InputError], tuple[str, str, str]]:
        """Pickle by the three parts (a Dask worker's error must unpickle in the flow's process)."""
        return (type(self), (self.file, self.field, self.message))

    @classmethod
    def from_validation(cls, file: str | Path, error: ValidationError, prefix: str = "") -> InputError:
        """Turn pydantic's first error into one line naming the field's dotted path."""
        first = error.errors()[0]
        loc = ".".join(str(part) for part in first["loc"])
        msg = first["msg"].removeprefix("Value error, ")
        named = re.match(r"^([A-Za-z_][\w.]*): (.+)$", msg)
        if named and (not loc or named.group(1).split(".")[0] == loc.split(".")[-1]):
            loc, msg = named.groups()
        field = ".".join(p for p in (prefix, loc) if p) or "<root>"
        return cls(file, field, msg)


class ConflictError(RuntimeError):
    """Another writer holds, or took, what this one meant to write: reported as one line, nothing
    written by this one (e.g. a dataset another run is committing to for longer than a writer waits)."""
