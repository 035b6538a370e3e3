"""``umigen train`` into an ``--out`` that holds checkpoints: refused unless ``--resume`` continues the
same run (the same dataset version and config); checkpoints record an absolute URI and a version."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import InputError
from storage import materialise
from tasks.policy import check_out_dir, pinned
from tests.flows.support import QUIET, ROOT
from tests.policy.support import tiny_train
from tests.policy.toy import write_toy_dataset
from tests.storage.test_materialise import make_episode

SAVED = Path("pretrained_model") / "train_config.json"


def test_the_same_run_is_refused_without_resume_and_continued_with_it(toy_uri: str, trained: Path) -> None:
    run = trained.parents[1]
    with pytest.raises(InputError, match=r"--out: holds checkpoints of this run \(up to 000040\): --resume"):
        check_out_dir(tiny_train(toy_uri, run, resume=False))
    check_out_dir(tiny_train(toy_uri, run, resume=True))


def test_another_dataset_is_refused_naming_both_versions(toy_uri: str, trained: Path, tmp_path: Path) -> None:
    other = write_toy_dataset(tmp_path / "other", seed=1)
    run = trained.parents[1]
    for resume, option in ((False, "--out"), (True, "--resume")):
        with pytest.raises(InputError) as err:
            check_out_dir(tiny_train(other, run, resume=resume))
        assert str(err.value) == (
            f"{run}: {option}: holds a run of another dataset or config (dataset: {toy_uri}@2, "
            f"this run {other}@2): pick a new --out"
        )


def test_another_config_is_refused_naming_the_field(toy_uri: str, trained: Path) -> None:
    with pytest.raises(InputError, match=r"--resume: .* \(seed: 3, this run 4\)"):
        check_out_dir(tiny_train(toy_uri, trained.parents[1], seed=4, resume=True))
    with pytest.raises(InputError, match=r"\(optimizer.lr: 0.001, this run 0.01\)"):
        check_out_dir(tiny_train(toy_uri, trained.parents[1], optimizer={"lr": 1e-2, "warmup_steps": 5}))


def test_a_checkpoint_records_an_absolute_uri_and_a_version_number(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    materialise("ds", [make_episode("a")], tag="kiwi")
    assert pinned("ds@kiwi") == pinned("ds") == f"{tmp_path / 'ds'}@1"


def test_an_older_checkpoint_naming_a_relative_path_and_a_tag_still_compares(
    trained: Path, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    materialise("ds", [make_episode("a")], tag="kiwi")
    run = tmp_path / "run"
    shutil.copytree(trained.parents[1], run)
    for saved in (run / "checkpoints").glob(f"*/{SAVED}"):
        saved.write_text(json.dumps(json.loads(saved.read_text()) | {"dataset": "ds@kiwi"}))
    check_out_dir(tiny_train(str(tmp_path / "ds"), run, resume=True))


def test_the_command_refuses_another_run_in_one_line(toy_uri: str, trained: Path, tmp_path: Path) -> None:
    other = write_toy_dataset(tmp_path / "other", seed=2)
    run = trained.parents[1]
    r = subprocess.run(
        [sys.executable, "-m", "flows.cli", "train", "--dataset", other, "--out", str(run), "--steps", "40"],
        env={**os.environ, **QUIET, "PYTHONPATH": str(ROOT)},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith(f"error: {run}: --out: holds a run of another dataset or config (dataset: ")
