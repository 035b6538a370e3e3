"""Physical bounds of input values, refused before any work is done (one line naming file and field).

A finite but huge value (a translation of 1e300 m) overflows to ``inf`` once squared or multiplied, and
writes clouds of ``inf``; a value past these bounds is a typo or a corrupt file, never a measurement.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

MAX_TRANSLATION_M = 1000.0
"""Largest translation of a pose, calibration transform or placement offset (a room, a hall)."""
MAX_DEPTH_M = 50.0
"""Farthest depth a depth range may keep (depth cameras see a few metres)."""
MAX_IMAGE_PX = 8192
"""Widest and tallest depth or colour image (PIL refuses larger as decompression bombs)."""
MAX_FOCAL_PX = 100 * MAX_IMAGE_PX
"""Longest focal length, in pixels."""
MAX_POINTS = 1_000_000
"""Most points a cloud may be sampled to per frame."""
MAX_GRIPPER_WIDTH_M = 1.0
"""Widest gripper opening."""
MAX_SPACING_M = 1.0
"""Largest spacing of a perturbation grid."""
MAX_VOXEL_M = 1.0
"""Largest voxel of a cloud thinning."""
MAX_DEPTH_SCALE = 0.1
"""Coarsest depth unit (metres per unit of a depth image)."""
MAX_MAGNITUDE = 1e6
"""Largest magnitude of any number of a generation spec (pixels, metres, radians)."""


def check_depth_range(near: float, far: float) -> None:
    """``0 <= near < far <= MAX_DEPTH_M`` (ValueError saying which fails)."""
    if not (0.0 <= near < far):
        raise ValueError(f"depth_range_m: {[near, far]} must satisfy 0 <= near < far")
    if far > MAX_DEPTH_M:
        raise ValueError(f"depth_range_m: far {far} m is past {MAX_DEPTH_M:g} m")


def check_translation(values: Iterable[float], what: str) -> None:
    """Every component finite and within ``MAX_TRANSLATION_M`` (ValueError naming ``what``)."""
    for v in values:
        if not math.isfinite(v) or abs(v) > MAX_TRANSLATION_M:
            raise ValueError(f"{what}: {v} is not a translation within ±{MAX_TRANSLATION_M:g} m")
