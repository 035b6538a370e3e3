"""Stack: pick cube A (from above, fingers across two faces) and set it on cube B, faces aligned."""

from __future__ import annotations

import numpy as np

from umigen.geometry.transforms import invert, rot_z
from umigen.sim.experts.base import (
    CLOSE,
    OPEN,
    Expert,
    Phase,
    down_pose,
    grip,
    nearest_yaw,
    shifted,
    yaw_of,
)
from umigen.sim.sim_env import PrivilegedState

HALF_A, HALF_B = 0.02, 0.025
"""Half sizes of cube A and cube B (m), as robosuite's Stack builds them."""


def _grasp_yaw(state: PrivilegedState) -> float:
    """Fingers across a pair of cube A's faces: of its two face axes, the one more across the line to
    cube B when B is near (open fingers reach 5 cm out), else the nearer to the current yaw."""
    a, b = state.objects["cubeA"], state.objects["cubeB"]
    yaw = nearest_yaw(yaw_of(a), yaw_of(state.ee), np.pi / 2)
    to_b = b[:2, 3] - a[:2, 3]
    if np.linalg.norm(to_b) < 0.12:
        heading = float(np.arctan2(to_b[1], to_b[0]))
        yaw = max((yaw, yaw + np.pi / 2), key=lambda y: abs(np.sin(y - heading)))
        yaw = nearest_yaw(yaw, yaw_of(state.ee), np.pi)
    return yaw


def _at_cube_a(state: PrivilegedState, height: float, yaw: float) -> np.ndarray:
    return down_pose(state.objects["cubeA"][:3, 3] + [0.0, 0.0, height], yaw)


def _over_cube_b(state: PrivilegedState, clearance: float) -> np.ndarray:
    """The ee pose that puts the held cube A ``clearance`` above cube B's top, faces aligned with B's."""
    a, b = state.objects["cubeA"], state.objects["cubeB"]
    T_ee_a = invert(state.ee) @ a
    turn = nearest_yaw(yaw_of(b), yaw_of(a), np.pi / 2) - yaw_of(a)
    goal_a = rot_z(turn) @ a
    goal_a[:3, 3] = b[:3, 3] + [0.0, 0.0, HALF_B + HALF_A + clearance]
    return goal_a @ invert(T_ee_a)


def stack_expert(robot: str) -> Expert:
    """The same expert on every arm (``robot`` is the expert factory's common argument)."""
    grasp: dict[str, float] = {}  # the grasp yaw, fixed when the approach starts

    def at_cube_a(state: PrivilegedState, height: float) -> np.ndarray:
        yaw = grasp.setdefault("yaw", _grasp_yaw(state))
        return _at_cube_a(state, height, yaw)

    return Expert(
        [
            Phase("above A", lambda s: at_cube_a(s, 0.08), OPEN),
            Phase("descend", lambda s: at_cube_a(s, 0.0), OPEN, speed=0.008, tol=0.004),
            grip("close", CLOSE, steps=8),
            Phase("lift", lambda s: shifted(s.ee, [0.0, 0.0, 0.10]), CLOSE, speed=0.01),
            Phase("over B", lambda s: _over_cube_b(s, 0.05), CLOSE, tol=0.004),
            Phase("lower", lambda s: _over_cube_b(s, 0.008), CLOSE, speed=0.005, tol=0.003),
            grip("release", OPEN, steps=6),
            Phase("retreat", lambda s: shifted(s.ee, [0.0, 0.0, 0.08]), OPEN),
        ]
    )
