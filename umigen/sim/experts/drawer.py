"""CloseDrawer: with the fingers closed, come down in front of the drawer's handle and push the drawer
shut along the cabinet's axis, then back off."""

from __future__ import annotations

import numpy as np

from umigen.sim.cabinet import DEPTH, HANDLE_REACH, HEIGHT
from umigen.sim.experts.base import CLOSE, Expert, Phase, down_pose, grip, nearest_yaw, yaw_of
from umigen.sim.sim_env import PrivilegedState

FINGER_HALF_THICKNESS = 0.012
"""From the ee (between the fingertips) to the closed fingers' face, across the closing axis (m)."""


def _in_front_of_handle(state: PrivilegedState, standoff: float, height: float, closed: bool) -> np.ndarray:
    """ee pose ``standoff`` in front of the handle bar's face (towards the robot), ``height`` above it,
    with the drawer where it is now or, if ``closed``, where it is once shut.

    ``standoff`` < 0 goes past the face: past the closed position, the push ends on the joint's stop.
    """
    cabinet = state.objects["cabinet"]
    frame = cabinet if closed else state.objects["drawer"]  # the drawer's frame is the cabinet's when shut
    inward = cabinet[:3, 0]  # the drawer closes along the cabinet's +x
    face_local = np.array([-DEPTH / 2 - HANDLE_REACH - standoff - FINGER_HALF_THICKNESS, 0.0, HEIGHT / 2])
    point = frame[:3, :3] @ face_local + frame[:3, 3] + [0.0, 0.0, height - 0.004]
    # closing axis along the handle bar (the cabinet's y), the fingers' flat side against it
    yaw = nearest_yaw(float(np.arctan2(inward[1], inward[0])) + np.pi / 2, yaw_of(state.ee), np.pi)
    return down_pose(point, yaw)


def drawer_expert(robot: str) -> Expert:
    """The same expert on every arm (``robot`` is the expert factory's common argument)."""
    return Expert(
        [
            grip("close fingers", CLOSE, steps=4),
            Phase("above", lambda s: _in_front_of_handle(s, 0.04, 0.08, False), CLOSE),
            Phase("descend", lambda s: _in_front_of_handle(s, 0.04, 0.0, False), CLOSE, speed=0.008),
            Phase("push", lambda s: _in_front_of_handle(s, -0.01, 0.0, True), CLOSE, speed=0.006, tol=0.012),
            Phase("back off", lambda s: _in_front_of_handle(s, 0.06, 0.04, True), CLOSE),
        ]
    )
