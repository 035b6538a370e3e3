"""Point-cloud reduction: voxel-grid thinning and farthest-point sampling (FPS).

FPS goes through fpsample's ``bucket_fps_kdline_sampling`` (QuickFPS), several times faster than
Open3D's legacy ``farthest_point_down_sample`` (``docs/performance.md``; ``bench/ingest.py`` prints
both). It is exact FPS (the textbook algorithm's samples, in its order) from its first sample,
and deterministic; but fpsample 1.0 reads ``start_idx`` in its k-d tree's order of the points, so the
first sample is not ``points[start]`` (``tests/geometry`` holds both facts).
"""

from __future__ import annotations

import fpsample
import numpy as np

from schemas.arrays import F64Array, FloatArray, I64Array, IntArray


def _kd_height(n_points: int) -> int:
    """Bucket-tree height; measured here best at 5 below 10k points and 6 from 20k to 50k points. At
    most ``log2(n_points)``: fpsample refuses a tree with more leaves than points."""
    return min(5 if n_points < 10_000 else 6, n_points.bit_length() - 1)


def farthest_point_indices(points: FloatArray, n: int, start: int = 0) -> I64Array:
    """Indices (n,) int64 of ``n`` farthest-point samples of ``points`` (M, 3); ``start`` picks the first
    sample (deterministically, though not ``points[start]``: see the module docstring).

    With ``M <= n`` every index is returned, in order.
    """
    m = len(points)
    if m <= n:
        return np.arange(m, dtype=np.int64)
    return _fps(points, n, start)


def farthest_point_order(points: FloatArray, start: int = 0) -> I64Array:
    """Indices (M,) int64: every point of ``points`` (M, 3) in farthest-point order. FPS is greedy, so
    the first ``n < M`` of them are ``farthest_point_indices(points, n, start)`` (which, asked for
    ``n >= M``, returns every index in input order instead)."""
    if len(points) <= 1:
        return np.arange(len(points), dtype=np.int64)
    return _fps(points, len(points), start)


def _fps(points: FloatArray, n: int, start: int) -> I64Array:
    pts = np.ascontiguousarray(points[:, :3], dtype=np.float32)
    idx = fpsample.bucket_fps_kdline_sampling(pts, n, h=_kd_height(len(points)), start_idx=start)
    return np.asarray(idx, dtype=np.int64)


def voxel_keys(points: FloatArray, voxel_m: float) -> I64Array:
    """(M,) int64: one key per voxel of size ``voxel_m`` (> 0) holding each of ``points`` (M, 3)."""
    keys = np.floor(points[:, :3] / voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    return (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]


def voxel_downsample_indices(points: FloatArray, voxel_m: float) -> I64Array:
    """Indices (K,) of one point per occupied voxel of size ``voxel_m`` (the first in input order), sorted."""
    if voxel_m <= 0 or len(points) == 0:
        return np.arange(len(points), dtype=np.int64)
    _, first = np.unique(voxel_keys(points, voxel_m), return_index=True)
    return np.sort(first)


def point_neighbours(points: FloatArray, k: int = 4) -> tuple[F64Array, I64Array]:
    """``(distance (M, k) float64, index (M, k) int64)`` of each point's ``k`` nearest other points of
    ``points`` (M, 3), nearest first; a cloud of ``k`` points or fewer pads with the point itself at
    distance inf."""
    from scipy.spatial import cKDTree

    m = len(points)
    if m == 0:
        return np.zeros((0, k)), np.zeros((0, k), dtype=np.int64)
    found, nearest = cKDTree(points[:, :3]).query(points[:, :3], k=min(k + 1, m))
    dist = np.asarray(found, dtype=np.float64).reshape(m, -1)[:, 1:]
    idx = np.asarray(nearest, dtype=np.int64).reshape(m, -1)[:, 1:]
    if dist.shape[1] < k:
        fill = k - dist.shape[1]
        dist = np.concatenate([dist, np.full((m, fill), np.inf)], axis=1)
        idx = np.concatenate([idx, np.repeat(np.arange(m)[:, None], fill, axis=1)], axis=1)
    return dist, idx.astype(np.int64)


def persistent_voxel_indices(
    points: FloatArray, frame: IntArray, voxel_m: float, min_frames: int
) -> I64Array:
    """Indices (K,) of one point (the first in input order) per voxel of size ``voxel_m`` that points of
    at least ``min_frames`` distinct frames fall in, sorted: ``points`` (M, 3) gathered from several
    frames, ``frame`` (M,) int the frame each comes from. What stays put across the frames persists;
    what moves between them (a gripper, in the base frame) does not."""
    if len(points) == 0:
        return np.arange(0, dtype=np.int64)
    _, first, voxel = np.unique(voxel_keys(points, voxel_m), return_index=True, return_inverse=True)
    frames = int(frame.max()) + 1
    seen = np.unique(voxel.reshape(-1) * frames + frame) // frames
    return np.sort(first[np.bincount(seen, minlength=len(first)) >= min_frames])
