"""Functions of optional parts of ``umigen`` (policy, sim), imported when a task first needs them."""

from __future__ import annotations

import importlib
from typing import Any


class UnavailableError(RuntimeError):
    """An optional part of UMIGen is not importable here: says which, why, and what to install."""


def require(module: str, name: str, extra: str) -> Any:
    """``module.name``, or ``UnavailableError`` naming the missing piece and the extra that provides it."""
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise UnavailableError(
            f"{module}.{name} is unavailable ({type(err).__name__}: {err}); "
            f"it needs UMIGen's '{extra}' extra (pip install -e '.[{extra}]')"
        ) from err
