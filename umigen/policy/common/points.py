"""Point-cloud preprocessing shared by the policy processors (numpy, one frame at a time).

A raw frame is ``(M, 6)`` float32 (xyz in the configured frame + rgb 0–255) whose first ``count`` rows
are real points. A processor is a chain of steps, each mapping real points ``(K, 6)`` to a subset, then
``fit_points`` brings the survivors to exactly the policy's ``(N, C)`` input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from umigen.geometry import farthest_point_indices, voxel_downsample_indices
from umigen.policy.constants import RAW_POINT_CHANNELS, RGB_SCALE

Step = Callable[[np.ndarray], np.ndarray]


def crop_box(lo: Sequence[float], hi: Sequence[float]) -> Step:
    """Keep points with ``lo <= xyz <= hi`` (inclusive, per axis)."""
    lo_a, hi_a = np.asarray(lo, np.float32), np.asarray(hi, np.float32)

    def step(points: np.ndarray) -> np.ndarray:
        xyz = points[:, :3]
        return points[np.all((xyz >= lo_a) & (xyz <= hi_a), axis=1)]

    return step


def clip_depth(near: float, far: float) -> Step:
    """Keep camera-frame points with depth ``near <= z <= far`` (drops spurious far readings)."""

    def step(points: np.ndarray) -> np.ndarray:
        z = points[:, 2]
        return points[(z >= near) & (z <= far)]

    return step


def voxel_sample(voxel_m: float) -> Step:
    """Keep one point per occupied ``voxel_m`` voxel."""

    def step(points: np.ndarray) -> np.ndarray:
        return points[voxel_downsample_indices(points, voxel_m)]

    return step


def fit_points(points: np.ndarray, n: int) -> np.ndarray:
    """``(K, C)`` to exactly ``(n, C)``: farthest-point sampling when ``K > n``; when ``K < n`` the points
    are repeated cyclically (duplicates leave a max-pooled feature unchanged, unlike zero padding, which
    would add a spurious point at the origin). No points at all gives zeros."""
    k = len(points)
    if k == 0:
        return np.zeros((n, points.shape[1]), dtype=np.float32)
    if k > n:
        return points[farthest_point_indices(points, n)]
    if k < n:
        return points[np.arange(n) % k]
    return points


class CloudProcessor:
    """Raw ``(M, 6)`` frames to policy inputs ``(N, C)``: ``steps``, then ``fit_points``; C = 3 keeps
    xyz, C = 6 keeps rgb scaled to [0, 1]."""

    def __init__(self, steps: Sequence[Step], num_points: int, channels: int) -> None:
        if channels not in (3, RAW_POINT_CHANNELS):
            raise ValueError(f"point channels must be 3 or 6, got {channels}")
        self.steps = list(steps)
        self.num_points = num_points
        self.channels = channels

    def __call__(self, cloud: np.ndarray, count: int | None = None) -> np.ndarray:
        """One frame ``(M, 6)`` (first ``count`` rows real) to ``(N, C)`` float32."""
        points = np.asarray(cloud, dtype=np.float32)[: len(cloud) if count is None else count]
        for step in self.steps:
            points = step(points)
        out = fit_points(points, self.num_points)[:, : self.channels].astype(np.float32, copy=True)
        if self.channels == RAW_POINT_CHANNELS:
            out[:, 3:] /= RGB_SCALE
        return out

    def frames(self, clouds: np.ndarray, counts: np.ndarray | None = None) -> np.ndarray:
        """``(F, M, 6)`` frames to ``(F, N, C)``."""
        out = np.empty((len(clouds), self.num_points, self.channels), dtype=np.float32)
        for i, cloud in enumerate(clouds):
            out[i] = self(cloud, None if counts is None else int(counts[i]))
        return out
