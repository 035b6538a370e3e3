"""``T_base_odom`` from points touched with the gripper tip at known robot-base positions.

The tip's position in ``odom`` at each touch is ``p_odom = T_odom_tracker(t) @ T_tracker_ee @ tip_ee``;
the touched positions ``p_base`` are known. The rigid transform minimising ``Σ |p_base - T p_odom|²`` is
the Kabsch (Umeyama without scale) solution: centre both sets, SVD of their cross-covariance, a
determinant fix against reflections.
"""

from __future__ import annotations

import dataclasses

import numpy as np

MIN_POINTS = 3
MIN_SPREAD_M = 0.02  # the second-largest extent of the touched points (a line gives no rotation about it)


@dataclasses.dataclass(frozen=True)
class RigidFit:
    """``T_a_b`` (4, 4) and its residuals: ``errors_m`` (N,) distance of each point after the fit."""

    T_a_b: np.ndarray
    errors_m: np.ndarray

    @property
    def rms_mm(self) -> float:
        return float(np.sqrt(np.mean(self.errors_m**2)) * 1000.0)

    @property
    def max_mm(self) -> float:
        return float(np.max(self.errors_m) * 1000.0)


def point_spread_m(points: np.ndarray) -> float:
    """The second-largest standard deviation of ``points`` (N, 3) along its principal axes (m)."""
    centred = points - points.mean(axis=0)
    return float(np.linalg.svd(centred, compute_uv=False)[1] / np.sqrt(len(points)))


def fit_rigid(p_a: np.ndarray, p_b: np.ndarray) -> RigidFit:
    """The rigid ``T_a_b`` with ``p_a ≈ T_a_b @ p_b`` for matched points ``p_a``, ``p_b`` (N, 3).

    Raises ValueError for fewer than ``MIN_POINTS`` points or points (nearly) on a line.
    """
    p_a, p_b = np.asarray(p_a, dtype=np.float64), np.asarray(p_b, dtype=np.float64)
    if p_a.shape != p_b.shape or p_a.ndim != 2 or p_a.shape[1] != 3:
        raise ValueError(f"need matching (N, 3) point sets, got {p_a.shape} and {p_b.shape}")
    if len(p_a) < MIN_POINTS:
        raise ValueError(f"need at least {MIN_POINTS} points, got {len(p_a)}")
    spread = point_spread_m(p_a)
    if spread < MIN_SPREAD_M:
        raise ValueError(
            f"the points lie nearly on a line (spread {spread * 1000:.1f} mm across it, need "
            f"{MIN_SPREAD_M * 1000:.0f} mm): touch points spread over an area"
        )
    mean_a, mean_b = p_a.mean(axis=0), p_b.mean(axis=0)
    H = (p_b - mean_b).T @ (p_a - mean_a)
    U, _, Vt = np.linalg.svd(H)
    fix = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ fix @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mean_a - R @ mean_b
    errors = np.linalg.norm(p_a - (p_b @ R.T + T[:3, 3]), axis=1)
    return RigidFit(T_a_b=T, errors_m=errors)
