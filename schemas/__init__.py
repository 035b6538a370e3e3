"""Typed values passed between UMIGen's steps and written to disk (pydantic v2 models).

This package imports nothing else of ours: every other layer may depend on it.
"""

from schemas.calibration import Calibration
from schemas.camera import Intrinsics
from schemas.episode import Episode, EpisodeMeta, Lineage
from schemas.errors import InputError
from schemas.session import SessionManifest
from schemas.transform import Transform

__all__ = [
    "Calibration",
    "Episode",
    "EpisodeMeta",
    "InputError",
    "Intrinsics",
    "Lineage",
    "SessionManifest",
    "Transform",
]
