"""Scripted experts as sequences of phases over privileged state.

An expert keeps a *commanded* pose ``T_base_ee`` and moves it, phase by phase, towards targets computed
from the ground-truth object poses when each phase starts, at most ``speed`` metres and ``turn`` radians
per control step. A phase ends once the command has reached its target and the measured end effector is
within ``tol`` of it (or after ``timeout`` steps). The action each step is the commanded pose plus the
gripper command (-1 open, +1 close), i.e. the benchmark's absolute 10-D action.

Orientation helpers assume a top-down grasp: ee z pointing down, ee x (the fingers' closing axis) at a
``yaw`` angle in the table plane.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from umigen.sim.actions import CLOSE, OPEN, pose_vector
from umigen.sim.sim_env import PrivilegedState

Target = Callable[[PrivilegedState], np.ndarray]
"""Computes a target ``T_base_ee`` (4, 4) from the state when a phase starts."""


def down_pose(position: np.ndarray, yaw: float) -> np.ndarray:
    """``T_base_ee`` (4, 4) with the ee at ``position``, z pointing down, closing axis x at ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = position
    return T


def shifted(T: np.ndarray, offset: Sequence[float]) -> np.ndarray:
    """``T`` (4, 4) translated by ``offset`` (3,) in the base frame."""
    out = np.array(T, dtype=np.float64)
    out[:3, 3] += offset
    return out


def yaw_of(T: np.ndarray) -> float:
    """Heading of a pose's x axis in the table plane (rad)."""
    return float(np.arctan2(T[1, 0], T[0, 0]))


def nearest_yaw(yaw: float, reference: float, period: float) -> float:
    """The angle ``yaw + k * period`` closest to ``reference`` (symmetries of a grasp)."""
    return reference + float(np.remainder(yaw - reference + period / 2, period) - period / 2)


@dataclass
class Phase:
    """Move to ``target`` (or hold, when None) with the gripper at ``grip``; see the module docstring.

    ``hold`` keeps the phase running at least that many steps after reaching (e.g. to let fingers close).
    """

    name: str
    target: Target | None
    grip: float
    speed: float = 0.012
    turn: float = 0.08
    tol: float = 0.006
    rot_tol: float = 0.05
    hold: int = 0
    timeout: int = 80


def grip(name: str, command: float, steps: int = 10) -> Phase:
    """Hold still while the gripper opens (``OPEN``) or closes (``CLOSE``) for ``steps`` steps."""
    return Phase(name, None, command, hold=steps, timeout=steps + 1)


def _step_towards(current: np.ndarray, target: np.ndarray, speed: float, turn: float) -> np.ndarray:
    """``current`` moved at most ``speed`` m and ``turn`` rad towards ``target`` (both (4, 4))."""
    out = np.eye(4)
    delta = target[:3, 3] - current[:3, 3]
    dist = float(np.linalg.norm(delta))
    out[:3, 3] = target[:3, 3] if dist <= speed else current[:3, 3] + delta * (speed / dist)
    rots = Rotation.from_matrix(np.stack([current[:3, :3], target[:3, :3]]))
    angle = float((rots[0].inv() * rots[1]).magnitude())
    if angle <= turn:
        out[:3, :3] = target[:3, :3]
    else:
        out[:3, :3] = Slerp([0.0, 1.0], rots)(turn / angle).as_matrix()
    return out


def _close(a: np.ndarray, b: np.ndarray, tol: float, rot_tol: float) -> bool:
    angle = Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()
    return bool(np.linalg.norm(a[:3, 3] - b[:3, 3]) <= tol and angle <= rot_tol)


class Expert:
    """Runs ``phases`` in order; ``act(state)`` gives the next 10-D action, ``done`` once all have run."""

    def __init__(self, phases: Sequence[Phase]) -> None:
        self._phases = list(phases)
        self._index = 0
        self._command: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self._grip = OPEN
        self._age = 0
        self._reached = 0

    @property
    def done(self) -> bool:
        return self._index >= len(self._phases)

    @property
    def phase(self) -> str:
        return "done" if self.done else self._phases[self._index].name

    def act(self, state: PrivilegedState) -> np.ndarray:
        if self._command is None:
            self._command = state.ee.copy()
        if not self.done:
            self._advance(state)
        return pose_vector(self._command, self._grip)

    def _advance(self, state: PrivilegedState) -> None:
        phase, command = self._phases[self._index], self._command
        assert command is not None, "act sets the command before the first advance"
        if self._age == 0:
            self._target = command.copy() if phase.target is None else phase.target(state)
        target = self._target
        assert target is not None, "a phase's target is set at its first step"
        self._grip = phase.grip
        self._command = _step_towards(command, target, phase.speed, phase.turn)
        self._age += 1
        at_target = np.array_equal(self._command, target) and _close(
            state.ee, target, phase.tol, phase.rot_tol
        )
        self._reached = self._reached + 1 if (at_target or phase.target is None) else 0
        if self._reached > phase.hold or self._age >= phase.timeout:
            self._index += 1
            self._age = 0
            self._reached = 0


__all__ = ["CLOSE", "OPEN", "Expert", "Phase", "down_pose", "grip", "nearest_yaw", "shifted", "yaw_of"]
