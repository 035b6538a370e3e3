"""Hold a target ``T_base_ee`` to the limits: inside the workspace box, and within one control period's
travel of the measured pose at the maximum speeds (a farther target is brought closer along the way).

The measured pose must itself be inside the box, give or take ``MEASURED_TOLERANCE_M`` of tracking
overshoot (a ``SafetyError`` otherwise); every target sent is inside it."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from schemas.robot import RobotLimits

MEASURED_TOLERANCE_M = 0.01  # how far outside the box a measured pose may be (tracking overshoot)


class SafetyError(RuntimeError):
    """The arm is somewhere the limits do not allow it to be driven from."""


@dataclasses.dataclass(frozen=True)
class Limited:
    """The target sent (4, 4) and what was changed: ``clipped`` (moved into the box), ``slowed``."""

    T_base_ee: np.ndarray
    clipped: bool
    slowed: bool


def limit_target(T_target: np.ndarray, T_current: np.ndarray, limits: RobotLimits) -> Limited:
    """``T_target`` (4, 4) held to ``limits`` given the measured pose ``T_current`` (4, 4)."""
    lo, hi = (np.asarray(c, dtype=np.float64) for c in limits.workspace_m)
    out = np.array(T_target, dtype=np.float64)
    boxed = np.clip(out[:3, 3], lo, hi)
    clipped = bool(np.any(boxed != out[:3, 3]))
    if not inside_box(T_current, limits, MEASURED_TOLERANCE_M):
        where = np.round(T_current[:3, 3], 4).tolist()
        raise SafetyError(f"the TCP at {where} m is outside the workspace {limits.workspace_m}")
    current = T_current[:3, 3]
    step = boxed - current
    reach = limits.max_speed_m_s * limits.period_s
    distance = float(np.linalg.norm(step))
    slowed = distance > reach
    out[:3, 3] = np.clip(current + step * (reach / distance), lo, hi) if slowed else boxed
    turn = Rotation.from_matrix(T_current[:3, :3]).inv() * Rotation.from_matrix(out[:3, :3])
    max_turn = np.radians(limits.max_rotation_deg_s) * limits.period_s
    if turn.magnitude() > max_turn:
        slowed = True
        partial = Rotation.from_rotvec(turn.as_rotvec() * (max_turn / turn.magnitude()))
        out[:3, :3] = (Rotation.from_matrix(T_current[:3, :3]) * partial).as_matrix()
    return Limited(out, clipped, slowed)


def inside_box(T_base_ee: np.ndarray, limits: RobotLimits, tol: float = 1e-9) -> bool:
    """Whether the TCP of ``T_base_ee`` (4, 4) lies inside the workspace box."""
    lo, hi = (np.asarray(c) for c in limits.workspace_m)
    p = T_base_ee[:3, 3]
    return bool(np.all(p >= lo - tol) and np.all(p <= hi + tol))
