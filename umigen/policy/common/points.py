"""Point-cloud preprocessing shared by the policy processors (numpy).

A raw frame is ``(M, 6)`` float32 (xyz in the configured frame + rgb 0–255) whose first ``count`` rows
are real points. A processor is a chain of steps, each mapping real points ``(K, 6)`` to a subset (a
crop, a depth clip, a voxel grid), then a sampling that brings the survivors to exactly the policy's
``(N, C)`` input:

- ``fps`` (DP3): farthest-point sampling, a function of the frame alone, so a dataset's frames are
  processed once (``frames``);
- ``random`` (iDP3): a uniform random choice of N of the kept points, drawn afresh every time the
  frame is used (iDP3 samples each training batch anew). A dataset's frames are then kept *prepared*
  (steps applied, ``(F, M, C)`` + counts, ``prepare_frames``) and each batch draws from them
  (``draw``).

Fewer kept points than N are repeated cyclically (duplicates leave a max-pooled feature unchanged,
unlike zero padding, which would add a spurious point at the origin); no points at all give zeros.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np

from umigen.geometry import farthest_point_indices, voxel_downsample_indices
from umigen.policy.constants import RAW_POINT_CHANNELS, RGB_SCALE

Step = Callable[[np.ndarray], np.ndarray]
Sampling = Literal["fps", "random"]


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
    """``(K, C)`` to exactly ``(n, C)`` by farthest-point sampling (module docstring for K < n)."""
    k = len(points)
    if k == 0:
        return np.zeros((n, points.shape[1]), dtype=np.float32)
    if k > n:
        return points[farthest_point_indices(points, n)]
    if k < n:
        return points[np.arange(n) % k]
    return points


def random_rows(counts: np.ndarray, rows: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(F, n) row indices into F frames of ``rows`` rows whose first ``counts`` (F,) are real: ``n``
    drawn uniformly without replacement from each frame's real rows, cycled when it has fewer."""
    keys = rng.random((len(counts), rows), dtype=np.float32)
    keys[np.arange(rows)[None, :] >= counts[:, None]] = np.inf  # padding sorts last
    order = np.argsort(keys, axis=1)
    cycle = np.arange(n)[None, :] % np.maximum(counts, 1)[:, None]
    return np.take_along_axis(order, cycle, axis=1)


class CloudProcessor:
    """Raw ``(M, 6)`` frames to policy inputs ``(N, C)``: ``steps``, then ``sampling`` (module docstring);
    C = 3 keeps xyz, C = 6 keeps rgb scaled to [0, 1]."""

    def __init__(self, steps: Sequence[Step], num_points: int, channels: int, sampling: Sampling = "fps"):
        if channels not in (3, RAW_POINT_CHANNELS):
            raise ValueError(f"point channels must be 3 or 6, got {channels}")
        self.steps = list(steps)
        self.num_points = num_points
        self.channels = channels
        self.sampling = sampling

    @property
    def deterministic(self) -> bool:
        """Whether a frame always gives the same input (then ``frames`` processes it once for good)."""
        return self.sampling == "fps"

    def prepare(self, cloud: np.ndarray, count: int | None = None) -> np.ndarray:
        """One frame ``(M, 6)`` (first ``count`` rows real) to the kept points ``(K, C)`` float32."""
        points = np.asarray(cloud, dtype=np.float32)[: len(cloud) if count is None else count]
        for step in self.steps:
            points = step(points)
        out = points[:, : self.channels].astype(np.float32, copy=True)
        if self.channels == RAW_POINT_CHANNELS:
            out[:, 3:] /= RGB_SCALE
        return out

    def __call__(
        self, cloud: np.ndarray, count: int | None = None, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """One frame ``(M, 6)`` to ``(N, C)`` float32; ``rng`` draws a ``random`` sampling's points."""
        points = self.prepare(cloud, count)
        if self.deterministic:
            return fit_points(points, self.num_points)
        if rng is None:
            raise ValueError("random point sampling needs a generator")
        if len(points) == 0:
            return np.zeros((self.num_points, self.channels), np.float32)
        return points[random_rows(np.array([len(points)]), len(points), self.num_points, rng)[0]]

    def frames(self, clouds: np.ndarray, counts: np.ndarray | None = None) -> np.ndarray:
        """``(F, M, 6)`` frames to their inputs ``(F, N, C)`` (a ``deterministic`` processor only)."""
        if not self.deterministic:
            raise ValueError("a random sampling draws anew each time: use prepare_frames and draw")
        out = np.empty((len(clouds), self.num_points, self.channels), dtype=np.float32)
        for i, cloud in enumerate(clouds):
            out[i] = self(cloud, None if counts is None else int(counts[i]))
        return out

    def prepare_frames(
        self, clouds: np.ndarray, counts: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(F, M, 6)`` frames to their kept points ``(F, M, C)`` (real rows first, zeros after) and
        how many each kept ``(F,)`` int64."""
        out = np.zeros((len(clouds), clouds.shape[1], self.channels), dtype=np.float32)
        kept = np.zeros(len(clouds), dtype=np.int64)
        for i, cloud in enumerate(clouds):
            points = self.prepare(cloud, None if counts is None else int(counts[i]))
            out[i, : len(points)], kept[i] = points, len(points)
        return out, kept

    def draw(self, prepared: np.ndarray, kept: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Inputs ``(F, N, C)`` drawn by ``rng`` from prepared frames ``(F, M, C)`` with ``kept`` (F,)."""
        rows = random_rows(kept, prepared.shape[1], self.num_points, rng)
        out = np.take_along_axis(prepared, rows[..., None], axis=1)
        out[kept == 0] = 0.0
        return out
