"""Visibility-aware optimisation: keep the points a camera at ``T_base_cam`` sees, then sample N.

A point is kept when it lies in front of the camera, projects inside ``[0, W) × [0, H)`` and has depth
in ``[near, far]`` (paper eq. for VAO). ``zbuffer`` also drops points more than ``margin`` behind the
nearest point of their depth-buffer cell (object-induced occlusion). Sampling is farthest-point to N,
zero-padded with the kept count reported when fewer remain.
"""

from __future__ import annotations

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import project_points, visible_mask


def zbuffer_mask(
    uv: np.ndarray, z: np.ndarray, intrinsics: Intrinsics, cell_px: int, margin_m: float
) -> np.ndarray:
    """(M,) bool: which points (pixel coords ``uv`` (M, 2), depth ``z`` (M,), all in view) are unoccluded."""
    w = -(-intrinsics.width // cell_px)
    cells = (uv[:, 1] // cell_px).astype(np.int64) * w + (uv[:, 0] // cell_px).astype(np.int64)
    nearest = np.full(w * (-(-intrinsics.height // cell_px)), np.inf)
    np.minimum.at(nearest, cells, z)
    return z <= nearest[cells] + margin_m


def visible_points(
    points_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: str = "none",
    cell_px: int = 4,
    margin_m: float = 0.01,
) -> np.ndarray:
    """Indices (K,) of the camera-frame points (M, 3) the camera sees."""
    return visible_subsets(points_cam[None], intrinsics, depth_range_m, occlusion, cell_px, margin_m)[0]


def visible_subsets(
    points_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: str = "none",
    cell_px: int = 4,
    margin_m: float = 0.01,
) -> list[np.ndarray]:
    """Per batch row, the indices of the camera-frame points (B, M, 3) the camera sees."""
    masks = visible_mask(points_cam, intrinsics, depth_range_m)
    out = []
    for b, mask in enumerate(masks):
        idx = np.flatnonzero(mask)
        if occlusion == "zbuffer" and idx.size:
            uv, z = project_points(points_cam[b, idx], intrinsics)
            idx = idx[zbuffer_mask(uv, z, intrinsics, cell_px, margin_m)]
        out.append(idx)
    return out
