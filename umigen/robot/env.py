"""``RobotEnv``: an arm backend seen as an evaluation environment (``umigen.policy.rollout.Env``).

A deployment therefore runs ``umigen.policy.rollout.rollout``, the loop evaluation runs: observations
through the policy's own point processor (``ObservationWindow``), action chunks executed in full. Each
action (10,: target xyz + rot6d in the base frame + gripper) is held to the limits
(``umigen.robot.safety``) before the backend moves; with ``dry_run`` nothing moves and each target is
reported instead. Any exception while driving the arm stops it (``backend.stop()``) before it goes on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from schemas.robot import RobotLimits
from umigen.robot.safety import Limited, limit_target
from umigen.sim.actions import pose_vector, vector_pose


class Backend(Protocol):
    """An arm with its wrist camera."""

    def reset(self, seed: int) -> Any:
        """Get ready; returns the first observation (attributes as ``umigen.sim.SimObservation``)."""
        ...

    def observe(self) -> Any: ...

    def T_base_ee(self) -> np.ndarray:
        """The measured TCP pose (4, 4)."""
        ...

    def send(self, T_base_ee: np.ndarray, gripper: float) -> bool:
        """Move towards the target for one control period; returns whether the task is done (a real arm
        cannot tell: False)."""
        ...

    def stop(self) -> None:
        """Stop the arm now."""
        ...

    def close(self) -> None: ...


@dataclasses.dataclass(frozen=True)
class Step:
    """One action as it was sent: the policy's target, what was sent, what the limits changed."""

    index: int
    target: np.ndarray
    sent: np.ndarray
    clipped: bool
    slowed: bool


class RobotEnv:
    """``backend`` driven by 10-D actions for at most ``horizon`` steps, within ``limits``."""

    def __init__(
        self,
        backend: Backend,
        limits: RobotLimits,
        horizon: int,
        *,
        dry_run: bool = False,
        report: Callable[[Step], None] = lambda step: None,
    ) -> None:
        self.backend, self.limits, self.horizon, self.dry_run = backend, limits, horizon, dry_run
        self.report = report
        self.steps: list[Step] = []

    def reset(self, seed: int) -> Any:
        return self._guarded(lambda: self.backend.reset(seed))

    def step(self, action: np.ndarray) -> tuple[Any, bool]:
        def move() -> tuple[Any, bool]:
            limited: Limited = limit_target(vector_pose(action), self.backend.T_base_ee(), self.limits)
            sent = pose_vector(limited.T_base_ee, action[9])
            step = Step(len(self.steps), np.asarray(action), sent, limited.clipped, limited.slowed)
            self.steps.append(step)
            self.report(step)
            if self.dry_run:
                return self.backend.observe(), False
            done = self.backend.send(limited.T_base_ee, float(action[9]))
            return self.backend.observe(), done

        return self._guarded(move)

    def _guarded(self, call: Callable[[], Any]) -> Any:
        try:
            return call()
        except BaseException:
            self.backend.stop()
            raise

    def close(self) -> None:
        self.backend.close()
