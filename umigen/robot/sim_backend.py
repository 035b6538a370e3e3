"""The simulator as an arm backend: ``umigen.sim.SimEnv`` (robosuite), the reference of ``deploy``.

Its observations are the simulator's own (the wrist camera's cloud, as its training data was made);
``send`` is one control step of ``SimEnv.step`` towards the target, and reports the task's success.
"""

from __future__ import annotations

import numpy as np

from umigen.sim.actions import pose_vector
from umigen.sim.sim_env import SimEnv, SimObservation


class SimBackend:
    """``task`` on ``robot`` in robosuite, rendering only the camera the policy reads."""

    def __init__(
        self, task: str, robot: str, *, points: int, camera_size: int = 84, camera: str = "wrist"
    ) -> None:
        self.env = SimEnv(task, robot, points=points, camera_size=camera_size, views=(camera,))
        self._last: SimObservation | None = None

    def reset(self, seed: int) -> SimObservation:
        self._last = self.env.reset(seed)
        return self._last

    def observe(self) -> SimObservation:
        return self._last if self._last is not None else self.env.observe()

    def T_base_ee(self) -> np.ndarray:
        return self.env.ee_pose()

    def send(self, T_base_ee: np.ndarray, gripper: float) -> bool:
        self._last, success = self.env.step(pose_vector(T_base_ee, gripper).astype(np.float64))
        return success

    def stop(self) -> None:
        """Nothing moves between steps in simulation."""

    def close(self) -> None:
        self.env.close()
