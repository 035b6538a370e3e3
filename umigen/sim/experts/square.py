"""NutAssemblySquare: grasp the square nut by its handle, carry it over the peg turned square to it,
lower it until it is well onto the peg and let it drop.

Of the four square-symmetric final yaws, the nut takes the nearest one whose handle points back enough
towards the arms (``HANDLE_CONE_COS``): with the handle pointing away (+x) the gripper holds the nut
beyond the peg, at the edge of the arms' reach. Of the gripper's two ways to hold the handle, the one
that keeps the wrist nearer its starting yaw, at the grasp and after the turn, is used.
"""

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

GRASP = np.array([0.062, 0.0, 0.0])
"""Where the fingers close on the handle, in the nut's frame: the handle runs along nut x from 0.029 to
0.079 (robosuite's square-nut.xml); 0.062 keeps the 2 cm wide fingers clear of the nut's frame."""
PEG_TOP_Z = 0.95
TURN = 0.05
"""Wrist turn per step (rad) while carrying out the grasp and the in-hand turns, which reach 180°
(faster, the Kinova3's arm swings off its path)."""
HANDLE_CONE_COS = {"Kinova3": -0.5}
"""Per arm, the largest cosine allowed between the handle's final direction and +x (default 0.5: not
within 60° of +x). The Kinova3 holds the nut's pose to a few mm only with its gripper on the arm's side
of the peg (handle within 60° of -x); a larger in-hand turn costs the Panda its wrist's joint range."""
NUT_HALF_HEIGHT = 0.01


class _Plan:
    """The nut's final yaw and the grasp yaw, fixed from the first state the expert sees."""

    def __init__(self, cone_cos: float) -> None:
        self.cone_cos = cone_cos
        self.final_yaw: float | None = None
        self.turn = 0.0
        self.grasp_yaw = 0.0

    def fix(self, state: PrivilegedState) -> None:
        if self.final_yaw is not None:
            return
        nut_yaw, home = yaw_of(state.objects["nut"]), yaw_of(state.ee)
        square = nearest_yaw(yaw_of(state.objects["peg"]), nut_yaw, np.pi / 2)
        options = [square + k * np.pi / 2 for k in (-2, -1, 0, 1, 2)]
        allowed = [y for y in options if np.cos(y) <= self.cone_cos]
        self.final_yaw = min(allowed, key=lambda y: abs(y - nut_yaw))
        self.turn = self.final_yaw - nut_yaw
        # fingers close across the handle (ee yaw = nut yaw + 90 deg, either way round): take the way
        # that keeps the wrist nearest its starting yaw both at the grasp and after the turn
        self.grasp_yaw = nearest_yaw(nut_yaw + np.pi / 2, home - self.turn / 2, np.pi)

    def at_handle(self, state: PrivilegedState, height: float) -> np.ndarray:
        self.fix(state)
        nut = state.objects["nut"]
        handle = nut[:3, :3] @ GRASP + nut[:3, 3]
        return down_pose(handle + [0.0, 0.0, height], self.grasp_yaw)

    def nut_over_peg(self, state: PrivilegedState, nut_z: float, turning: bool) -> np.ndarray:
        """ee pose putting the held nut's centre over the peg at height ``nut_z`` at its final yaw;
        ``turning``: the nut still has the planned turn ahead (else it is already about square)."""
        nut, peg = state.objects["nut"], state.objects["peg"]
        assert self.final_yaw is not None, "fixed at the handle, before the nut is carried"
        T_ee_nut = invert(state.ee) @ nut
        turn = nearest_yaw(self.final_yaw - yaw_of(nut), self.turn if turning else 0.0, 2 * np.pi)
        goal = rot_z(turn) @ nut
        goal[:3, 3] = [peg[0, 3], peg[1, 3], nut_z]
        return goal @ invert(T_ee_nut)


def square_expert(robot: str) -> Expert:
    plan = _Plan(HANDLE_CONE_COS.get(robot, 0.5))
    above_peg = PEG_TOP_Z + NUT_HALF_HEIGHT
    return Expert(
        [
            Phase("above", lambda s: plan.at_handle(s, 0.08), OPEN, turn=TURN),
            Phase("descend", lambda s: plan.at_handle(s, 0.005), OPEN, speed=0.008, tol=0.004),
            grip("close", CLOSE, steps=10),
            Phase("lift", lambda s: shifted(s.ee, [0.0, 0.0, above_peg + 0.06 - s.ee[2, 3]]), CLOSE),
            Phase(
                "over peg",
                lambda s: plan.nut_over_peg(s, above_peg + 0.04, True),
                CLOSE,
                turn=TURN,
                timeout=120,
            ),
            Phase(
                "align",
                lambda s: plan.nut_over_peg(s, above_peg + 0.01, False),
                CLOSE,
                speed=0.004,
                tol=0.002,
            ),
            Phase("insert", lambda s: plan.nut_over_peg(s, PEG_TOP_Z - 0.03, False), CLOSE, speed=0.005),
            grip("release", OPEN, steps=10),
            Phase("retreat", lambda s: shifted(s.ee, [0.0, 0.0, 0.08]), OPEN),
        ]
    )
