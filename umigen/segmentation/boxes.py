"""Point-in-box membership (strict on every axis, as DemoGen tests it, in float64)."""

from __future__ import annotations

import numpy as np

from schemas.annotation import Box
from schemas.arrays import BoolArray, FloatArray


def in_box(points: FloatArray, box: Box) -> BoolArray:
    """(...,) bool: which of ``points`` (..., 3) lie strictly inside ``box``."""
    p = np.asarray(points[..., :3], dtype=np.float64)
    lo, hi = np.asarray(box.min), np.asarray(box.max)
    return np.all((p > lo) & (p < hi), axis=-1)
