"""``deploy``: a checkpoint driving an arm backend, through the loop and the point pipeline evaluation
uses (``umigen.policy.rollout``: ``ObservationWindow`` with the checkpoint's processor, chunks executed
whole), with the backend wrapped in ``RobotEnv`` (limits, dry run, a stop on any exception)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import torch

from schemas.robot import RobotLimits
from umigen.policy.checkpoint import load_policy
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.factory import make_processor
from umigen.policy.rollout import ObservationWindow, actor, rollout
from umigen.robot.env import Backend, RobotEnv, Step


@dataclasses.dataclass(frozen=True)
class DeployResult:
    """How the run ended: ``success`` (a simulator can tell; a real arm: False), control ``steps``, and
    how many targets the limits ``clipped`` into the workspace or ``slowed``."""

    success: bool
    steps: int
    clipped: int
    slowed: int


def deploy(
    policy: Diffusion3DPolicy | str | Path,
    backend: Backend,
    limits: RobotLimits,
    *,
    horizon: int,
    seed: int = 0,
    dry_run: bool = False,
    report: Callable[[Step], None] = lambda step: None,
) -> DeployResult:
    """Run ``policy`` (or the checkpoint at that path) on ``backend`` for at most ``horizon`` control
    steps or until the task succeeds; ``backend`` is closed at the end, whatever happens."""
    if not isinstance(policy, Diffusion3DPolicy):
        policy = load_policy(policy)
    window = ObservationWindow(policy.config, make_processor(policy.config))
    env = RobotEnv(backend, limits, horizon, dry_run=dry_run, report=report)
    generator = torch.Generator()
    generator.manual_seed(seed)
    try:
        success, steps = rollout(env, actor(policy, generator), window, seed)
    finally:
        env.close()
    return DeployResult(
        success=success,
        steps=steps,
        clipped=sum(s.clipped for s in env.steps),
        slowed=sum(s.slowed for s in env.steps),
    )
