"""The closed loop of one evaluation trial: observations → policy → action chunk → environment.

Environments follow the sim engineer's agreed API (``umigen.sim.SimEnv``): ``reset(seed) -> obs``,
``step(action (10,)) -> (obs, success)``, ``horizon`` (max steps), ``close()``; an observation has the
clouds of ``constants.SIM_CLOUDS`` (``wrist_cloud`` (M, 6) base frame, ``wrist_view_cam`` (M, 6) the
wrist camera's own view in its frame, ``front_cloud`` (M, 6) base frame), ``agent_pos`` (10,) and
optionally each cloud's count (``wrist_count``, ...): how many leading points are distinct (the rest
repeat them). A processor that samples points at random draws them from a generator seeded by the
trial's reset seed, so a trial sees the same inputs wherever it runs. As diffusion_policy's
``MultiStepWrapper`` does, the
first observation fills the whole ``n_obs_steps`` history, and all ``n_action_steps`` actions of a
chunk are executed before the policy is queried again (stopping early on success or at the horizon).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import torch

from schemas.policy import DiffusionPolicyConfig
from umigen.policy.common.points import CloudProcessor
from umigen.policy.constants import OBS_POINTS, OBS_STATE, SIM_CLOUDS

Policy = Callable[[dict[str, torch.Tensor]], np.ndarray]  # obs (1, To, ...) → actions (n_action_steps, A)


class Env(Protocol):
    horizon: int

    def reset(self, seed: int) -> Any: ...

    def step(self, action: np.ndarray) -> tuple[Any, bool]: ...

    def close(self) -> None: ...


class ObservationWindow:
    """The last ``n_obs_steps`` preprocessed observations of a rollout, as a batch of one."""

    def __init__(self, config: DiffusionPolicyConfig, processor: CloudProcessor) -> None:
        self.attribute, self.count_attribute = SIM_CLOUDS[(config.points.camera, config.points.frame)]
        self.processor = processor
        self.rng = np.random.default_rng(0)
        self.n_obs_steps = config.n_obs_steps
        self.frames: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.n_obs_steps)

    def _frame(self, obs: Any) -> tuple[np.ndarray, np.ndarray]:
        count = getattr(obs, self.count_attribute, None)
        cloud = self.processor(np.asarray(getattr(obs, self.attribute), dtype=np.float32), count, self.rng)
        return cloud, np.asarray(obs.agent_pos, dtype=np.float32)

    def reset(self, obs: Any, seed: int = 0) -> None:
        """Start a trial at ``obs``; ``seed`` seeds the processor's random point draws."""
        self.rng = np.random.default_rng(seed)
        frame = self._frame(obs)
        self.frames.extend([frame] * self.n_obs_steps)

    def push(self, obs: Any) -> None:
        self.frames.append(self._frame(obs))

    def tensors(self) -> dict[str, torch.Tensor]:
        """``point_cloud`` (1, To, N, C) and ``agent_pos`` (1, To, S)."""
        clouds, states = zip(*self.frames, strict=True)
        return {
            OBS_POINTS: torch.from_numpy(np.stack(clouds))[None],
            OBS_STATE: torch.from_numpy(np.stack(states))[None],
        }


def actor(policy: Any, generator: torch.Generator) -> Policy:
    """The ``Policy`` callable of a loaded ``Diffusion3DPolicy``: its action chunk, noise from
    ``generator``."""

    def act(obs: dict[str, torch.Tensor]) -> np.ndarray:
        return policy.predict_action(obs, generator)[0].numpy()

    return act


def observed_points(config: DiffusionPolicyConfig) -> int:
    """How many points per frame the policy's camera must deliver (before its own processing)."""
    return config.points.source_points or config.shape_meta.num_points


def rollout(env: Env, policy: Policy, window: ObservationWindow, seed: int) -> tuple[bool, int]:
    """Run one trial from ``env.reset(seed)``; returns (success, environment steps taken)."""
    window.reset(env.reset(seed), seed)
    steps = 0
    while steps < env.horizon:
        for action in policy(window.tensors()):
            obs, success = env.step(np.asarray(action, dtype=np.float64))
            steps += 1
            if success:
                return True, steps
            if steps >= env.horizon:
                return False, steps
            window.push(obs)
    return False, steps
