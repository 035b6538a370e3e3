"""Visibility-aware optimisation: keep the points a camera at ``T_base_cam`` sees, then sample N.

A point is kept when it lies in front of the camera, projects inside ``[0, W) × [0, H)`` and has depth
in ``[near, far]`` (paper eq. for VAO). ``zbuffer`` also drops points more than ``margin`` behind the
nearest point of their depth-buffer cell (object-induced occlusion). Sampling is farthest-point to N,
zero-padded with the kept count reported when fewer remain.
"""

from __future__ import annotations

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import farthest_point_indices, project_points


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
    uv, z = project_points(points_cam, intrinsics)
    near, far = depth_range_m
    with np.errstate(invalid="ignore"):
        keep = (
            (z > 0)
            & (z >= near)
            & (z <= far)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < intrinsics.width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < intrinsics.height)
        )
    idx = np.flatnonzero(keep)
    if occlusion == "zbuffer" and idx.size:
        idx = idx[zbuffer_mask(uv[idx], z[idx], intrinsics, cell_px, margin_m)]
    return idx


def sample_visible(visible: np.ndarray, n: int, xyz: np.ndarray, order: np.ndarray | None) -> np.ndarray:
    """``n`` indices among ``visible`` (sorted indices into ``xyz`` (M, 3)).

    With ``order`` (a farthest-point ordering of all M points, computed once per source frame), the
    first ``n`` visible points in that order are taken; otherwise exact FPS runs on the visible set.
    """
    if len(visible) <= n:
        return visible
    if order is not None:
        seen = np.zeros(len(xyz), dtype=bool)
        seen[visible] = True
        picked = order[seen[order]][:n]
        if len(picked) == n:
            return picked
    return visible[farthest_point_indices(xyz[visible], n)]
