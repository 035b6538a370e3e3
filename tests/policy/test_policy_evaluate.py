"""The rollout loop and seeded evaluation, against a pure-numpy stand-in of ``umigen.sim.SimEnv``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

from schemas.policy import EvalReport
from tests.policy import toy
from tests.policy.support import tiny_dp3
from umigen.policy import evaluate
from umigen.policy.evaluation import plan_jobs
from umigen.policy.factory import make_processor
from umigen.policy.report import comparison_table, read_report
from umigen.policy.rollout import ObservationWindow, rollout


@dataclass
class ToyObservation:
    wrist_cloud: np.ndarray
    wrist_view_cam: np.ndarray
    front_cloud: np.ndarray
    agent_pos: np.ndarray
    step: int


class ToyEnv:
    """The toy reaching task behind the agreed SimEnv API (``horizon``, ``reset``, ``step``, ``close``)."""

    horizon = 30

    def __init__(
        self,
        task: str,
        robot: str,
        *,
        points: int = 512,
        camera_size: int = 84,
        seed: int = 0,
        views=("wrist",),
    ) -> None:
        self.task, self.robot, self.points, self.views = task, robot, points, views
        self.steps = 0
        self.closed = False

    def _obs(self) -> ToyObservation:
        base, _, view = toy.clouds(self.state, self.points + toy.PAD, self.rng)
        real = slice(0, self.points)
        return ToyObservation(base[real], view[real], base[real], toy.agent_pos(self.state), self.steps)

    def reset(self, seed: int) -> ToyObservation:
        self.rng = np.random.default_rng(seed)
        self.state = toy.reset(self.rng)
        self.steps = 0
        return self._obs()

    def step(self, action: np.ndarray) -> tuple[ToyObservation, bool]:
        assert action.shape == (10,)
        self.state = toy.apply(self.state, action)
        self.steps += 1
        return self._obs(), toy.success(self.state)

    def close(self) -> None:
        self.closed = True


class ScriptedPolicy:
    """Reads the target from the cloud's centroid and the ee from agent_pos; ``move=False`` stays put."""

    def __init__(self, chunk: int, move: bool = True) -> None:
        self.chunk, self.move = chunk, move
        self.calls: list[dict[str, torch.Tensor]] = []

    def __call__(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        self.calls.append(obs)
        target = obs["point_cloud"][0, -1, :, :3].mean(0).numpy().astype(np.float64)
        s = toy.ToyState(target, obs["agent_pos"][0, -1, :3].numpy().astype(np.float64), toy.OPEN_M)
        out = []
        for _ in range(self.chunk):
            a = toy.expert_action(s) if self.move else np.concatenate([s.ee, toy.ROT6D, [-1.0]])
            out.append(a)
            s = toy.apply(s, a)
        return np.stack(out)


def _window() -> ObservationWindow:
    config = tiny_dp3()
    return ObservationWindow(config, make_processor(config))


def test_rollout_succeeds_with_an_expert_and_stops_early() -> None:
    env, policy = (
        ToyEnv("reach", "Panda", points=32, camera_size=84, seed=0, views=("wrist",)),
        ScriptedPolicy(chunk=4),
    )
    success, steps = rollout(env, policy, _window(), seed=3)
    assert success and steps == env.steps < env.horizon
    assert len(policy.calls) == -(-steps // 4)  # one query per executed chunk of 4


def test_rollout_fails_at_the_horizon() -> None:
    env, policy = (
        ToyEnv("reach", "Panda", points=32, camera_size=84, seed=0, views=("wrist",)),
        ScriptedPolicy(chunk=4, move=False),
    )
    assert rollout(env, policy, _window(), seed=3) == (False, ToyEnv.horizon)
    assert env.steps == ToyEnv.horizon and len(policy.calls) == 8  # 7 full chunks + 2 of the 8th


def test_observation_history_is_padded_with_the_first_frame() -> None:
    env, policy = (
        ToyEnv("reach", "Panda", points=32, camera_size=84, seed=0, views=("wrist",)),
        ScriptedPolicy(chunk=3, move=False),
    )
    rollout(env, policy, _window(), seed=0)
    first, second = policy.calls[0], policy.calls[1]
    assert first["point_cloud"].shape == (1, 2, 32, 3) and first["agent_pos"].shape == (1, 2, 10)
    torch.testing.assert_close(first["point_cloud"][0, 0], first["point_cloud"][0, 1])
    # after a chunk of 3 actions the history holds the observations after steps 2 and 3
    assert not torch.equal(second["point_cloud"][0, 0], second["point_cloud"][0, 1])


def test_jobs_cover_every_trial_once() -> None:
    jobs = plan_jobs(["lift", "can"], ["Panda"], trials=5, workers=4)
    assert [(j.task, j.robot) for j in jobs] == [("lift", "Panda")] * 2 + [("can", "Panda")] * 2
    assert [j.trials for j in jobs[:2]] == [[0, 1, 2], [3, 4]] and {j.placement for j in jobs} == {None}
    placed = plan_jobs(["lift"], ["Panda"], trials=3, workers=2, placements=2)
    assert [(j.placement, j.trials) for j in placed] == [(0, [0, 1, 2]), (1, [0, 1, 2])]


def _report(trained: Path, workers: int, out_dir: Path | None = None, on_trial=None) -> EvalReport:
    return evaluate(
        trained,
        ["reach"],
        ["Panda", "UR5e"],
        trials=3,
        seed=11,
        workers=workers,
        out_dir=out_dir,
        env_factory=ToyEnv,
        **({"on_trial": on_trial} if on_trial else {}),
    )


def test_evaluate_is_seeded_and_reports_tasks_by_arms(trained: Path, tmp_path: Path) -> None:
    report = _report(trained, workers=1, out_dir=tmp_path)
    assert report.policy == "dp3" and report.trials == 3
    assert [(c.task, c.robot) for c in report.cells] == [("reach", "Panda"), ("reach", "UR5e")]
    for cell in report.cells:
        assert len(cell.steps) == 3 and 0 <= cell.successes <= 3
        assert all(1 <= s <= ToyEnv.horizon for s in cell.steps)
    # the same scenes (seed + trial) and policy noise on every arm: identical outcomes on identical envs
    assert report.cell("reach", "Panda").steps == report.cell("reach", "UR5e").steps
    assert _report(trained, workers=1).cells == report.cells
    assert read_report(tmp_path / "eval_report.json") == report
    md = (tmp_path / "eval_report.md").read_text().splitlines()
    p, u = report.cell("reach", "Panda"), report.cell("reach", "UR5e")
    assert md[0] == "| Task | Panda | UR5e |"
    assert md[2] == f"| reach | {p.successes}/3 | {u.successes}/3 |"


def test_parallel_spawned_workers_give_the_same_report_and_report_every_trial(trained: Path) -> None:
    heard: dict[int, list[tuple[int, int]]] = {1: [], 2: []}
    one, two = (
        _report(trained, workers=w, on_trial=lambda d, t, w=w: heard[w].append((d, t))) for w in (1, 2)
    )
    assert two.cells == one.cells
    assert heard[1] == heard[2] == [(k, 6) for k in range(1, 7)]  # 2 arms × 3 trials, one call each


def test_comparison_table_shows_rates(trained: Path) -> None:
    report = _report(trained, workers=1)
    table = comparison_table({"W-DP3": report, "G-DP3": report}, robot="Panda")
    rate = 100 * report.cell("reach", "Panda").rate
    assert table.splitlines()[2] == f"| reach | {rate:.1f}% | {rate:.1f}% |"
    with pytest.raises(KeyError, match="Kinova3"):
        report.cell("reach", "Kinova3")
