"""Lift: grasp the cube from above (fingers across a pair of faces) and raise it 15 cm."""

from __future__ import annotations

import numpy as np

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


def _at_cube(state: PrivilegedState, height: float) -> np.ndarray:
    cube = state.objects["cube"]
    yaw = nearest_yaw(yaw_of(cube), yaw_of(state.ee), np.pi / 2)
    return down_pose(cube[:3, 3] + [0.0, 0.0, height], yaw)


def lift_expert(robot: str) -> Expert:
    """The same expert on every arm (``robot`` is the expert factory's common argument)."""
    return Expert(
        [
            Phase("above", lambda s: _at_cube(s, 0.08), OPEN),
            Phase("descend", lambda s: _at_cube(s, 0.0), OPEN, speed=0.008, tol=0.004),
            grip("close", CLOSE, steps=8),
            Phase("lift", lambda s: shifted(s.ee, [0.0, 0.0, 0.15]), CLOSE, speed=0.01),
        ]
    )
