"""The dominant plane of a depth frame (the table): RANSAC on a pixel-grid subsample, refined on inliers.

A plane is ``n · p + c = 0`` in the camera frame with the unit normal ``n`` facing the camera, so ``c``
(> 0) is the camera's distance to it. Sampling is seeded, so a frame always gives the same plane.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import deproject_depth

SAMPLE_POINTS = 1500
ITERATIONS = 100
INLIER_M = 0.004
MIN_INLIER_FRACTION = 0.3
MIN_INLIERS = 200


@dataclasses.dataclass(frozen=True)
class Plane:
    """``normal`` (3,) unit, facing the camera; ``offset_m`` its distance; ``inliers`` the support."""

    normal: np.ndarray
    offset_m: float
    inliers: int


def _refine(points: np.ndarray) -> tuple[np.ndarray, float]:
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre, full_matrices=False)[2][2]
    return normal, -float(normal @ centre)


def fit_plane(
    depth_m: np.ndarray, intrinsics: Intrinsics, depth_range_m: tuple[float, float], seed: int = 0
) -> Plane | None:
    """The frame's dominant plane, or None when under ``MIN_INLIER_FRACTION`` of its points support one."""
    stride = max(1, int(np.sqrt(depth_m.size / (4 * SAMPLE_POINTS))))
    sub = intrinsics.strided(stride)
    points = deproject_depth(depth_m[::stride, ::stride], sub, depth_range_m)[0].astype(np.float64)
    if len(points) < MIN_INLIERS:
        return None
    rng = np.random.default_rng(seed)
    if len(points) > SAMPLE_POINTS:
        points = points[rng.choice(len(points), SAMPLE_POINTS, replace=False)]
    triples = points[rng.integers(0, len(points), size=(ITERATIONS, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    good = lengths > 1e-9
    normals = normals[good] / lengths[good, None]
    offsets = -np.einsum("ij,ij->i", normals, triples[good, 0])
    support = np.abs(points @ normals.T + offsets) < INLIER_M  # (P, candidates)
    best = int(np.argmax(support.sum(axis=0)))
    inliers = points[support[:, best]]
    if len(inliers) < max(MIN_INLIERS, MIN_INLIER_FRACTION * len(points)):
        return None
    normal, offset = _refine(inliers)
    near = np.abs(points @ normal + offset) < INLIER_M
    normal, offset = _refine(points[near])
    if offset < 0:  # face the camera
        normal, offset = -normal, -offset
    return Plane(normal=normal, offset_m=offset, inliers=int(near.sum()))
