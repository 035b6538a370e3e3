"""A stand-in for ur_rtde's three interfaces (the arm is not here): the arm's TCP follows each accepted
servoL target at once; every command is logged; the connection can be lost after a number of servoL
commands (from then on ``isConnected`` is False and commands raise, as ur_rtde's do)."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class FakeArm:
    """The shared state of the three interfaces of one arm."""

    tcp_pose: list[float]
    lose_after: int | None = None
    servo_targets: list[list[float]] = dataclasses.field(default_factory=list)
    digital_out: list[tuple[int, bool]] = dataclasses.field(default_factory=list)
    calls: list[str] = dataclasses.field(default_factory=list)
    connected: bool = True

    def interfaces(self):
        arm = self

        class Control:
            def __init__(self, host: str, frequency: float = -1.0) -> None:
                arm.calls.append(f"control {host} {frequency:g} Hz")

            def isConnected(self) -> bool:
                return arm.connected

            def initPeriod(self) -> int:
                return len(arm.calls)

            def waitPeriod(self, start: int) -> None:
                arm.calls.append("waitPeriod")

            def servoL(self, pose, speed, acceleration, time, lookahead_time, gain) -> bool:
                if not arm.connected:
                    raise RuntimeError("RTDE control script is not running")
                if arm.lose_after is not None and len(arm.servo_targets) >= arm.lose_after:
                    arm.connected = False
                    raise RuntimeError("RTDE connection lost")
                arm.servo_targets.append(list(pose))
                arm.tcp_pose = list(pose)
                arm.calls.append("servoL")
                return True

            def servoStop(self, a: float = 10.0) -> bool:
                arm.calls.append("servoStop")
                if not arm.connected:
                    raise RuntimeError("not connected")
                return True

            def stopScript(self) -> None:
                arm.calls.append("stopScript")

            def disconnect(self) -> None:
                arm.calls.append("disconnect control")

        class Receive:
            def __init__(self, host: str) -> None:
                pass

            def isConnected(self) -> bool:
                return arm.connected

            def getActualTCPPose(self) -> list[float]:
                if not arm.connected:
                    raise RuntimeError("not connected")
                return list(arm.tcp_pose)

            def disconnect(self) -> None:
                arm.calls.append("disconnect receive")

        class IO:
            def __init__(self, host: str) -> None:
                pass

            def setStandardDigitalOut(self, pin: int, value: bool) -> bool:
                arm.digital_out.append((pin, bool(value)))
                return True

            def disconnect(self) -> None:
                arm.calls.append("disconnect io")

        return Control, Receive, IO

    def targets_xyz(self) -> np.ndarray:
        return np.array([p[:3] for p in self.servo_targets]).reshape(-1, 3)
