"""A Universal Robots arm (the paper's UR5) through ``ur_rtde`` (the ``ur-rtde`` package), with the wrist
camera: each target is streamed with ``servoL`` for one control period (``initPeriod``/``waitPeriod``
keep the rate); the gripper is a digital output, when one is configured.

Frames: the UR's TCP must be set (teach pendant, or ``setTcp``) to the policy's ``ee`` (the tool centre
point between the fingertips); ``T_base_robot`` maps the UR's base frame into the policy's base frame.
A lost connection (either interface reports it, or a command fails) raises ``ConnectionLostError`` after a
best-effort ``servoStop`` and ``stopScript``; so does every other error through ``RobotEnv``.

``rtde_control`` / ``rtde_receive`` / ``rtde_io`` are imported only when an arm is connected, so this
module imports without them; ``interfaces`` lets a test pass stand-ins of the three classes.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from schemas.robot import RobotLimits
from umigen.geometry import compose, invert
from umigen.robot.wrist_camera import FieldObservation, WristCamera

LOOKAHEAD_S = 0.1
GAIN = 300.0
OPEN_WIDTH_M, CLOSED_WIDTH_M = 0.085, 0.0


class ConnectionLostError(RuntimeError):
    """The arm's RTDE connection is gone; the arm was told to stop."""


@dataclasses.dataclass(frozen=True)
class GripperOutput:
    """The gripper on digital output ``pin``: closed when the action's gripper value is below
    ``closed_below_m`` (a width, as handheld data has) or, with None, above 0 (a -1/+1 command)."""

    pin: int
    closed_below_m: float | None = None

    def closes(self, value: float) -> bool:
        return value < self.closed_below_m if self.closed_below_m is not None else value > 0.0


def ur_interfaces() -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """ur_rtde's control, receive and IO interface classes."""
    import rtde_control
    import rtde_io
    import rtde_receive

    return rtde_control.RTDEControlInterface, rtde_receive.RTDEReceiveInterface, rtde_io.RTDEIOInterface


def pose_to_matrix(pose: list[float]) -> np.ndarray:
    """A UR pose ``[x, y, z, rx, ry, rz]`` (metres, axis-angle) as (4, 4)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(pose[3:6]).as_matrix()
    T[:3, 3] = pose[:3]
    return T


def matrix_to_pose(T: np.ndarray) -> list[float]:
    return [*map(float, T[:3, 3]), *map(float, Rotation.from_matrix(T[:3, :3]).as_rotvec())]


class URBackend:
    """The arm at ``host`` and its wrist ``camera``."""

    def __init__(
        self,
        host: str,
        camera: WristCamera,
        limits: RobotLimits,
        *,
        T_base_robot: np.ndarray | None = None,
        gripper: GripperOutput | None = None,
        interfaces: tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]] | None = None,
    ) -> None:
        control, receive, io = interfaces or ur_interfaces()
        self.control = control(host, limits.control_hz)
        self.receive = receive(host)
        self.io = io(host) if gripper is not None else None
        self.camera, self.limits, self.gripper = camera, limits, gripper
        self.T_base_robot = np.eye(4) if T_base_robot is None else np.asarray(T_base_robot, dtype=np.float64)
        self.width_m = OPEN_WIDTH_M
        self.stopped = False

    def _check(self) -> None:
        if not (self.control.isConnected() and self.receive.isConnected()):
            raise ConnectionLostError("the RTDE connection to the arm was lost")

    def T_base_ee(self) -> np.ndarray:
        self._check()
        return compose(self.T_base_robot, pose_to_matrix(self.receive.getActualTCPPose()))

    def reset(self, seed: int) -> FieldObservation:
        self.camera.start()
        return self.observe()

    def observe(self) -> FieldObservation:
        return self.camera.observation(self.T_base_ee(), self.width_m)

    def send(self, T_base_ee: np.ndarray, gripper: float) -> bool:
        self._check()
        pose = matrix_to_pose(compose(invert(self.T_base_robot), T_base_ee))
        start = self.control.initPeriod()
        try:
            accepted = self.control.servoL(pose, 0.0, 0.0, self.limits.period_s, LOOKAHEAD_S, GAIN)
        except RuntimeError as err:
            raise ConnectionLostError(f"servoL failed: {err}") from err
        if not accepted:
            raise ConnectionLostError("the arm refused servoL (protective stop, or the program stopped)")
        if self.gripper is not None:
            assert self.io is not None, "the IO interface is opened with a gripper"
            closed = self.gripper.closes(gripper)
            self.io.setStandardDigitalOut(self.gripper.pin, closed)
            self.width_m = CLOSED_WIDTH_M if closed else OPEN_WIDTH_M
        self.control.waitPeriod(start)
        return False

    def stop(self) -> None:
        """Stop servoing and the control script (best effort: the connection may be gone)."""
        if self.stopped:
            return
        self.stopped = True
        for call in (self.control.servoStop, self.control.stopScript):
            with contextlib.suppress(RuntimeError):
                call()

    def close(self) -> None:
        self.stop()
        self.camera.stop()
        for interface in (self.control, self.receive, self.io):
            if interface is not None:
                interface.disconnect()
