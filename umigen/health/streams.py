"""Checks of the streams' timing and the tracker's own signals (no images needed).

Depth frames: the nominal period is the median interval; an interval of ``k`` periods (``k ≥ 1.5``)
means ``round(k) - 1`` dropped frames, one under half a period (or an image equal to its predecessor's)
a duplicated frame.

Poses: a *jump* is a step of the pose stream that departs from the local motion: the step's translation
(rotation) differs from the median step of its ``JUMP_WINDOW`` neighbours on each side by more than
``jump_m`` (``jump_deg``). Smooth hand motion changes little from one tracker sample to the next, a
relocalisation moves the pose at once. A *gap* is a time without a pose longer than ``max_pose_gap_s``.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import median_filter
from scipy.spatial.transform import Rotation

from schemas.health import HealthCheck, HealthThresholds

JUMP_WINDOW = 3


def frame_timing(
    t: np.ndarray, equal_images: int, limits: HealthThresholds
) -> tuple[HealthCheck, HealthCheck]:
    """The dropped- and duplicated-frame checks of depth timestamps ``t`` (T,) s; ``equal_images``: how
    many frames repeat their predecessor's image."""
    dt = np.diff(t)
    period = float(np.median(dt)) if dt.size else 0.0
    ratio = dt / period if period > 0 else np.zeros(0)
    gaps = np.flatnonzero(ratio >= 1.5)
    dropped = int(np.sum(np.round(ratio[gaps]) - 1))
    close = int(np.sum(ratio < 0.5))
    where = ", ".join(f"{int(np.round(ratio[g])) - 1} at {t[g + 1] - t[0]:.2f} s" for g in gaps[:3])
    drops = HealthCheck(
        name="dropped frames",
        passed=bool(dropped <= limits.max_dropped_frames),
        value=dropped,
        threshold=limits.max_dropped_frames,
        unit="frames",
        detail=f"period {period * 1000:.1f} ms" + (f"; {where}" if where else ""),
    )
    duplicated = close + equal_images
    dups = HealthCheck(
        name="duplicated frames",
        passed=bool(duplicated <= limits.max_duplicated_frames),
        value=duplicated,
        threshold=limits.max_duplicated_frames,
        unit="frames",
        detail=f"{close} under half a period after the previous, {equal_images} repeat its image",
    )
    return drops, dups


def _departures(steps: np.ndarray) -> np.ndarray:
    """(S,) distance of each step (S, 3) from the median step of its neighbours."""
    local = median_filter(steps, size=(2 * JUMP_WINDOW + 1, 1), mode="nearest")
    return np.linalg.norm(steps - local, axis=1)


def pose_jumps(t: np.ndarray, T_odom_tracker: np.ndarray, limits: HealthThresholds) -> HealthCheck:
    """Jumps of the pose stream (module docstring)."""
    step_m = _departures(np.diff(T_odom_tracker[:, :3, 3], axis=0))
    R = Rotation.from_matrix(T_odom_tracker[:, :3, :3])
    step_deg = np.degrees(_departures((R[:-1].inv() * R[1:]).as_rotvec()))
    jumps = np.flatnonzero((step_m > limits.jump_m) | (step_deg > limits.jump_deg))
    first = f"; first at {t[jumps[0] + 1] - t[0]:.2f} s" if jumps.size else ""
    return HealthCheck(
        name="pose jumps",
        passed=jumps.size == 0,
        value=float(step_m.max() * 1000.0) if step_m.size else 0.0,
        threshold=limits.jump_m * 1000.0,
        unit="mm",
        detail=f"{jumps.size} jumps (largest step {step_deg.max() if step_deg.size else 0:.2f}° off the "
        f"local motion){first}",
    )


def pose_gaps(t: np.ndarray, limits: HealthThresholds) -> HealthCheck:
    """The longest time without a pose."""
    dt = np.diff(t)
    longest = float(dt.max()) if dt.size else 0.0
    return HealthCheck(
        name="pose gaps",
        passed=bool(longest <= limits.max_pose_gap_s),
        value=longest * 1000.0,
        threshold=limits.max_pose_gap_s * 1000.0,
        unit="ms",
        detail=f"{int(np.sum(dt > limits.max_pose_gap_s))} gaps, "
        f"median pose period {np.median(dt) * 1000:.1f} ms",
    )


def tracker_confidence(confidence: np.ndarray | None, limits: HealthThresholds) -> HealthCheck:
    """The share of pose samples below ``min_confidence`` (``confidence`` (C, 2): time, level)."""
    if confidence is None:
        return HealthCheck(name="tracker confidence", passed=None, detail="no pose_confidence.csv")
    low = confidence[:, 1] < limits.min_confidence
    fraction = float(np.mean(low))
    first = f"; first at {confidence[low][0, 0] - confidence[0, 0]:.2f} s" if low.any() else ""
    return HealthCheck(
        name="tracker confidence",
        passed=bool(fraction <= limits.max_low_confidence_fraction),
        value=fraction,
        threshold=limits.max_low_confidence_fraction,
        unit="of samples",
        detail=f"below {limits.min_confidence}: {int(low.sum())} of {len(low)}, lowest "
        f"{int(confidence[:, 1].min())}{first}",
    )
