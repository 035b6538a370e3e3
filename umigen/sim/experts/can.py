"""PickPlaceCan: grasp the can from above, carry it over the bins' walls and set it down in its
compartment of the target bin (the quadrant at +x, +y of the bin's centre), then back off.

The can goes to the compartment's corner nearest the arms' bases (still clear of the walls), since the
compartment's centre lies at the edge of the Panda's and IIWA's reach."""

from __future__ import annotations

import numpy as np

from umigen.sim.experts.base import CLOSE, OPEN, Expert, Phase, down_pose, grip, shifted, yaw_of
from umigen.sim.sim_env import PrivilegedState

DROP_OFFSET = (0.06, 0.07)
"""Where the can is set down, from the target bin's centre (m); its compartment spans (0, 0.195) along x
and (0, 0.245) along y from there, walls 5 mm thick, can radius 3.5 cm."""
CARRY_Z = 1.0
"""Height of the ee while carrying (the bins' walls end at z = 0.9)."""


def _at_can(state: PrivilegedState, height: float) -> np.ndarray:
    return down_pose(state.objects["can"][:3, 3] + [0.0, 0.0, height], yaw_of(state.ee))


def _over_compartment(state: PrivilegedState, z: float) -> np.ndarray:
    """ee pose putting the held can over the compartment's centre, with the ee at height ``z``."""
    goal = state.objects["bin"][:3, 3] + [*DROP_OFFSET, 0.0]
    offset = state.objects["can"][:3, 3] - state.ee[:3, 3]  # the can below the fingers
    T = state.ee.copy()
    T[:3, 3] = [goal[0] - offset[0], goal[1] - offset[1], z]
    return T


def can_expert(robot: str) -> Expert:
    """The same expert on every arm (``robot`` is the expert factory's common argument)."""
    return Expert(
        [
            Phase("above", lambda s: _at_can(s, 0.10), OPEN),
            Phase("descend", lambda s: _at_can(s, 0.01), OPEN, speed=0.008, tol=0.004),
            grip("close", CLOSE, steps=10),
            Phase("lift", lambda s: shifted(s.ee, [0.0, 0.0, CARRY_Z - s.ee[2, 3]]), CLOSE, speed=0.012),
            Phase("carry", lambda s: _over_compartment(s, CARRY_Z), CLOSE, speed=0.015, timeout=100),
            Phase("lower", lambda s: _over_compartment(s, 0.91), CLOSE, speed=0.008),
            grip("release", OPEN, steps=8),
            Phase("retreat", lambda s: shifted(s.ee, [0.0, 0.0, 0.10]), OPEN),
        ]
    )
