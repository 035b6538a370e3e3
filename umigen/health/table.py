"""Drift and the depth–pose time offset from the table plane seen across frames.

The table is at rest, so its plane in ``odom`` — each frame's camera-frame plane moved by the tracker's
``T_odom_cam(t) = T_odom_tracker(t) @ T_tracker_cam`` — must be the same in every frame. Two faults
break that:

- a *time offset* ``τ`` between the streams: the plane agrees across frames only with the poses taken
  at ``t + τ``; ``τ`` is found by minimising the planes' spread over a grid of candidate offsets
  (1 ms apart, then a parabola through the best three). The camera's motion towards and away from the
  table and its tilts carry the signal;
- *drift* of the tracker (the T265's visual–inertial odometry): at the best ``τ`` the plane in ``odom``
  still wanders. Its offset range (mm) and its normal's spread (degrees) are reported. Only drift
  along the table's normal and tilts show: the plane cannot see drift parallel to itself.

A frame's poses must exist over the whole searched range of ``τ``; frames near the streams' ends are
left out. Frames whose plane is more than ``MAX_NORMAL_DEG`` from the median normal in ``odom`` saw
something else (the hand, the object held close) and are left out too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from umigen.geometry import compose, interpolate_poses
from umigen.health.plane import Plane

STEP_S = 0.001
MAX_NORMAL_DEG = 10.0
NORMAL_WEIGHT_M = 0.5  # a normal's spread in radians counts like an offset spread of this many metres
MIN_FRAMES = 10


@dataclasses.dataclass(frozen=True)
class TableFit:
    """``offset_s``: the best ``τ`` (poses at ``t + τ`` match depth at ``t``); ``drift_mm``, ``tilt_deg``
    at that ``τ``; ``frames``: how many planes were used."""

    offset_s: float
    drift_mm: float
    tilt_deg: float
    frames: int


def _planes_in_odom(
    t: np.ndarray,
    planes: list[Plane],
    t_pose: np.ndarray,
    T_odom_tracker: np.ndarray,
    T_tracker_cam: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Normals (..., F, 3) and offsets (..., F) in ``odom`` of the F camera-frame ``planes`` seen at times
    ``t`` (..., F): one interpolation for every time at once."""
    T_odom_cam = compose(interpolate_poses(t.reshape(-1), t_pose, T_odom_tracker), T_tracker_cam)
    T_odom_cam = T_odom_cam.reshape(*t.shape, 4, 4)
    n_cam = np.stack([p.normal for p in planes])
    c_cam = np.array([p.offset_m for p in planes])
    n_odom = np.einsum("...fij,fj->...fi", T_odom_cam[..., :3, :3], n_cam)
    return n_odom, c_cam - np.einsum("...fi,...fi->...f", n_odom, T_odom_cam[..., :3, 3])


def _spread(n: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(...,) spread of planes (..., F, 3), (..., F) across their F frames."""
    return np.var(c, axis=-1) + NORMAL_WEIGHT_M**2 * np.sum(np.var(n, axis=-2), axis=-1)


def _consistent(n: np.ndarray) -> np.ndarray:
    median = np.median(n, axis=0)
    median /= np.linalg.norm(median)
    return np.degrees(np.arccos(np.clip(n @ median, -1, 1))) <= MAX_NORMAL_DEG


def fit_table(
    t: np.ndarray,
    planes: list[Plane | None],
    t_pose: np.ndarray,
    T_odom_tracker: np.ndarray,
    T_tracker_cam: np.ndarray,
    search_s: float,
) -> TableFit | None:
    """The table fit of depth frames at ``t`` (F,) with their planes (None: no plane found), or None when
    fewer than ``MIN_FRAMES`` frames see the table inside the searched range."""
    inside = (t - search_s >= t_pose[0]) & (t + search_s <= t_pose[-1])
    seen = [(i, p) for i, p in enumerate(planes) if p is not None and inside[i]]
    if len(seen) < MIN_FRAMES:
        return None
    t_k, planes_k = t[[i for i, _ in seen]], [p for _, p in seen]
    n0, _ = _planes_in_odom(t_k, planes_k, t_pose, T_odom_tracker, T_tracker_cam)
    same = _consistent(n0)
    if same.sum() < MIN_FRAMES:
        return None
    t_k, planes_k = t_k[same], [p for p, s in zip(planes_k, same, strict=True) if s]
    taus = np.arange(-search_s, search_s + STEP_S / 2, STEP_S)
    cost = _spread(
        *_planes_in_odom(t_k[None] + taus[:, None], planes_k, t_pose, T_odom_tracker, T_tracker_cam)
    )
    best = int(np.argmin(cost))
    tau = float(taus[best])
    if 0 < best < len(taus) - 1:
        a, b, c = cost[best - 1 : best + 2]
        curvature = a - 2 * b + c
        tau += 0.5 * STEP_S * (a - c) / curvature if curvature > 0 else 0.0
    n, c_odom = _planes_in_odom(t_k + tau, planes_k, t_pose, T_odom_tracker, T_tracker_cam)
    mean = n.mean(axis=0) / np.linalg.norm(n.mean(axis=0))
    return TableFit(
        offset_s=tau,
        drift_mm=float(np.ptp(c_odom) * 1000.0),
        tilt_deg=float(np.degrees(np.max(np.arccos(np.clip(n @ mean, -1, 1))))),
        frames=len(t_k),
    )
