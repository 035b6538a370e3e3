"""``deploy`` with the simulator backend runs a trained checkpoint to success on Lift (``-m slow``: a
small W-DP3 training on scripted-expert demos takes tens of minutes on a 2-core CPU).

Resumable by hand: ``UMIGEN_DEPLOY_LIFT_DIR=runs/deploy_lift pytest -m slow tests/robot`` keeps the
demos and the checkpoint there between runs.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from schemas.policy import OptimizerConfig, TrainConfig
from schemas.robot import RobotLimits
from storage import materialise
from tasks.policy import final_checkpoint
from umigen.policy import make_config, train
from umigen.policy.checkpoint import load_policy
from umigen.policy.rollout import observed_points
from umigen.robot.deploy import deploy
from umigen.robot.sim_backend import SimBackend
from umigen.sim import collect_expert_episodes
from umigen.sim.spec import CONTROL_FREQ_HZ, task_spec

pytestmark = [pytest.mark.slow, pytest.mark.timeout(0)]  # collection and training: no time limit

DEMOS, STEPS, TRIALS = 20, 1500, 5


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    root = Path(os.environ.get("UMIGEN_DEPLOY_LIFT_DIR") or tmp_path_factory.mktemp("deploy_lift"))
    dataset = root / "lift_panda"
    if not dataset.exists():
        materialise(str(dataset), collect_expert_episodes("Lift", "Panda", DEMOS, seed=0), tag="expert")
    config = TrainConfig(
        dataset=f"{dataset}@expert",
        out_dir=root / "wdp3",
        policy=make_config("dp3", "cpu", camera="wrist", frame="base"),
        steps=STEPS,
        batch_size=64,
        optimizer=OptimizerConfig(lr=1e-4),
        checkpoint_every=500,
        progress=False,
        seed=0,
        num_threads=1,  # beside other work on a small machine, one thread trains fastest
    )
    if not final_checkpoint(config).is_dir():
        train(config)
    return final_checkpoint(config)


def test_deploy_runs_a_trained_checkpoint_to_success_on_lift(checkpoint):
    policy = load_policy(checkpoint)
    spec = task_spec("Lift")
    limits = RobotLimits(
        workspace_m=spec.workspace, max_speed_m_s=1.0, max_rotation_deg_s=360.0, control_hz=CONTROL_FREQ_HZ
    )
    results = []
    for seed in range(TRIALS):
        backend = SimBackend("Lift", "Panda", points=observed_points(policy.config))
        results.append(deploy(policy, backend, limits, horizon=spec.horizon, seed=1000 + seed))
    assert sum(r.success for r in results) >= TRIALS - 1, results
    assert all(r.clipped == 0 for r in results)  # the policy stays in the workspace by itself
