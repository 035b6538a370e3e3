"""Observation fidelity: how a generated point cloud compares with what the simulated camera sees.

- ``symmetric_nn_distance``: mean nearest-neighbour distance from each cloud to the other, averaged over
  both directions (m); 0 for identical clouds.
- ``unseen_share``: share of generated points the camera could not have seen: behind it, outside the
  image, outside the depth range, or (with a depth image) more than ``occlusion_tol`` behind the surface
  the camera sees along their ray.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from schemas.camera import Intrinsics
from umigen.geometry.camera import project_points
from umigen.geometry.transforms import apply, invert


def symmetric_nn_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean nearest-neighbour distance between point sets ``a`` (N, 3) and ``b`` (M, 3)."""
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return 0.5 * (float(np.mean(d_ab)) + float(np.mean(d_ba)))


def unseen_share(
    points_base: np.ndarray,
    T_base_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    depth_m: np.ndarray | None = None,
    occlusion_tol: float = 0.01,
) -> float:
    """Share of ``points_base`` (N, 3) the camera at ``T_base_cam`` could not see (module docstring).

    ``depth_m`` (H, W), top row first: the depth the camera measures there; None skips the occlusion test.
    """
    if len(points_base) == 0:
        return float("nan")
    cam = apply(invert(T_base_cam), np.asarray(points_base, dtype=np.float64))
    uv, z = project_points(cam, intrinsics)
    near, far = depth_range_m
    with np.errstate(invalid="ignore"):
        # the pixel a point falls in (pixel centres at integers: pixel u spans [u - 0.5, u + 0.5))
        u, v = np.floor(uv[:, 0] + 0.5), np.floor(uv[:, 1] + 0.5)
        seen = (
            (z >= near) & (z <= far) & (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)
        )
    if depth_m is not None and seen.any():
        rows, cols = v[seen].astype(int), u[seen].astype(int)
        seen[np.flatnonzero(seen)] = z[seen] <= depth_m[rows, cols] + occlusion_tol
    return float(1.0 - seen.mean())
