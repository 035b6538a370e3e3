"""``umigen policy export``: what inference loads of a checkpoint, without its training state."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from schemas import InputError
from tests.flows.support import QUIET, ROOT
from umigen.policy import export_pretrained, load_policy


def _mb(folder: Path) -> float:
    return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file()) / 1e6


def test_an_export_loads_the_same_policy_in_a_third_of_the_checkpoint(trained: Path, tmp_path: Path) -> None:
    out = export_pretrained(trained.parents[1], tmp_path / "export")  # a run's --out: its last checkpoint
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "model.safetensors", "train_config.json"]
    assert _mb(out) < 0.5 * _mb(trained)
    a, b = load_policy(trained), load_policy(out)
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        torch.testing.assert_close(x, y, rtol=0, atol=0, msg=name)
    assert export_pretrained(trained, out) == out  # an earlier export is replaced


def test_an_export_never_replaces_another_folder(trained: Path, tmp_path: Path) -> None:
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("mine")
    with pytest.raises(InputError, match="exists and is not an exported policy"):
        export_pretrained(trained, tmp_path / "notes")
    assert (tmp_path / "notes" / "a.txt").read_text() == "mine"


def test_the_command_exports_and_says_how_much_smaller(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "policy"
    r = subprocess.run(
        [sys.executable, "-m", "flows.cli", "policy", "export", str(trained), "--out", str(out)],
        env={**os.environ, **QUIET, "PYTHONPATH": str(ROOT)},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{out}: ") and f"(the checkpoint {trained}: " in r.stdout
