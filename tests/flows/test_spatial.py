"""``umigen experiment spatial``: the spatial-generalisation experiment, one resumable flow per task.

The tiny config (1 source, 2 points and no grid around them, 20 training steps, 1 trial per point, on
the Panda and the UR5e) runs end to end; killed during a
training and run again, it finds collection and generation cached and resumes that training from its
last checkpoint."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from schemas.spatial import SpatialConfig, SpatialReport
from tasks.spatial import EXPERIMENTS, read_config
from tests.flows.support import QUIET, ROOT
from tests.flows.test_cli import umigen

TINY = {
    "task": "Lift",
    "sources": [[0.0, 0.0]],
    "points": [[-0.1, 0.1], [0.1, -0.1]],
    "perturbation": {"count": 1},
    "evaluation": {"trials": 1, "random_trials": 0, "arms": ["UR5e"]},
    "train": {"steps": 20, "batch_size": 8, "checkpoint_every": 5, "log_every": 1},
    "cloud_points": 512,
    "fidelity_episodes": 1,
}


@pytest.mark.parametrize("task", ["Lift", "PickPlaceCan", "CloseDrawer"])
def test_each_tasks_committed_config_is_the_issues_protocol_inside_its_region(task: str) -> None:
    config = read_config(EXPERIMENTS / f"{task}.yaml", task)
    sources, points = {"Lift": (3, 8), "PickPlaceCan": (6, 5), "CloseDrawer": (3, 5)}[task]
    assert (len(config.sources), len(config.points)) == (sources, points)
    assert len(config.generated_xy()) == 9 * points and config.evaluation.trials == 10
    assert config.evaluation.random_trials == 30 and config.evaluation.arms == ["UR5e", "Kinova3", "IIWA"]


def test_a_config_point_outside_the_region_or_another_tasks_config_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "points": [[0.0, 0.0], [0.3, 0.0]]}))
    r = umigen(
        "experiment", "spatial", "--task", "Lift", "--config", str(bad), "--work-dir", str(tmp_path / "w")
    )
    assert r.returncode == 2 and r.stderr.strip() == (
        f"error: {bad}: points: point 1 (0.3, 0) is outside Lift's workspace "
        "(cube: x in [-0.12, 0.12], y in [-0.12, 0.12] m)"
    )
    work = ("--work-dir", str(tmp_path / "w"))
    r = umigen("experiment", "spatial", "--task", "CloseDrawer", "--config", str(bad), *work)
    assert r.returncode == 2 and "task: the config is Lift's, the command asks for CloseDrawer" in r.stderr
    assert not (tmp_path / "w").exists()


def _start(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "flows.cli", *args],
        env={**os.environ, **QUIET, "PYTHONPATH": str(ROOT), **env},
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _kill_during_training(proc: subprocess.Popen, train: Path, timeout_s: float = 600) -> Path:
    """Kill ``proc``'s process group once a training under ``train`` has saved its first checkpoint
    (step 5); returns that training's folder."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        saved = [p for p in train.glob("*/checkpoints/last") if p.read_text().strip() == "000005"]
        if saved:  # the checkpoint, and the pointer a resumed training reads
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return saved[0].parents[1]
        assert proc.poll() is None, proc.stderr.read()[-3000:] if proc.stderr else ""
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    raise AssertionError("no training checkpoint in time")


def _steps(training: Path) -> list[int]:
    return [json.loads(line)["step"] for line in (training / "train_log.jsonl").read_text().splitlines()]


def test_a_tiny_experiment_killed_during_training_resumes_and_reports(
    prefect_api: str, tmp_path: Path
) -> None:
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    work, out = tmp_path / "work", tmp_path / "out"
    args = ["experiment", "spatial", "--task", "Lift", "--config", str(config), "--work-dir", str(work)]
    args += ["--out", str(out)]
    env = {"PREFECT_API_URL": prefect_api, "UMIGEN_RESULTS_DIR": str(tmp_path / "res")}
    began = time.monotonic()
    killed = _kill_during_training(_start(args, env), work / "Lift" / "train")
    checkpoint = killed / "checkpoints" / "000005"
    saved = checkpoint.stat().st_mtime_ns
    before = _steps(killed)  # the steps logged before the kill: 5 or more
    assert not (out / "spatial_Lift.json").exists()

    r = umigen(*args, env=env, timeout=900)
    wall_s = time.monotonic() - began
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.splitlines()

    def line(start: str) -> str:
        return next(x for x in lines if start in x)

    assert ", cached (" in line("Lift sources: 1 episodes")
    assert ", cached (" in line("Lift oracle: 2 episodes")
    for vao in ("on", "off"):
        assert line(f"Lift generate vao {vao}: 2 episodes").endswith("1/1 branches cached, commit cached")
    steps = _steps(killed)
    assert steps[: len(before)] == before and steps[len(before)] == 6  # resumed from the checkpoint at 5
    assert steps.count(1) == 1 and steps[-1] == 20  # never restarted from scratch, and finished
    assert checkpoint.stat().st_mtime_ns == saved and (killed / "checkpoints" / "000020").is_dir()

    report = SpatialReport.model_validate_json((out / "spatial_Lift.json").read_text())
    assert [p.xy for p in report.points] == [(-0.1, 0.1), (0.1, -0.1)]
    for point in report.points:
        for policy in ("vao_on", "vao_off", "source_only", "oracle"):
            assert getattr(point, policy).trials == 1
    assert report.random.vao_on is None  # random_trials: 0
    assert [p.trials for p in report.arms["UR5e"].points] == [1, 1]
    assert {n: d.episodes for n, d in report.datasets.items()} == {
        "vao_on": 2,
        "vao_off": 2,
        "source_only": 1,
        "oracle": 2,
    }
    assert report.datasets["vao_on"].fidelity is not None and report.datasets["vao_on"].fidelity.episodes == 1
    assert report.config == SpatialConfig.model_validate(TINY) and report.commands[0].startswith(
        "umigen experiment"
    )
    md = (out / "spatial_Lift.md").read_text()
    assert "| (-0.100, 0.100) |" in md and "![success per evaluated point](spatial_Lift.png)" in md
    assert (out / "spatial_Lift.png").stat().st_size > 5000
    assert "[robosuite" not in r.stderr  # its warnings stay off the terminal without --verbose
    print(f"tiny spatial experiment, killed and resumed: {wall_s:.0f} s")
