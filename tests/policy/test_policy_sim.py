"""Rollouts of a (barely trained) checkpoint in the real robosuite environments (``-m slow``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from umigen.policy import evaluate

sim = pytest.importorskip("umigen.sim")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not hasattr(sim, "SimEnv"), reason="umigen.sim does not export SimEnv yet"),
]


def test_evaluate_drives_the_real_sim_env(trained: Path, tmp_path: Path) -> None:
    report = evaluate(trained, "Lift", ["Panda", "UR5e"], trials=1, seed=0, workers=2, out_dir=tmp_path)
    assert [(c.task, c.robot, c.trials) for c in report.cells] == [("Lift", "Panda", 1), ("Lift", "UR5e", 1)]
    assert all(len(c.steps) == 1 and c.steps[0] >= 1 for c in report.cells)
    assert (tmp_path / "eval_report.md").read_text().startswith("| Task | Panda | UR5e |")
