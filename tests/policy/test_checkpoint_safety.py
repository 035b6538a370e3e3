"""A checkpoint that cannot be trusted is refused at load, in one line: corrupt or non-finite weights,
and a ``checkpoints/last`` that leads outside its run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from schemas import InputError
from umigen.policy import load_policy
from umigen.policy.checkpoint import last_checkpoint


@pytest.fixture
def copy(trained: Path, tmp_path: Path) -> Path:
    """A copy of the trained run (its out_dir), to break."""
    run = tmp_path / "run"
    shutil.copytree(trained.parent.parent, run)
    return run


def test_a_truncated_model_file_is_one_line(copy: Path) -> None:
    model = copy / "checkpoints" / "000040" / "pretrained_model" / "model.safetensors"
    model.write_bytes(model.read_bytes()[:1000])
    with pytest.raises(InputError, match=r"model.safetensors: file: not a readable safetensors file") as err:
        load_policy(copy)
    assert "\n" not in str(err.value)


def test_nan_weights_are_found_at_load(copy: Path) -> None:
    model = copy / "checkpoints" / "000040" / "pretrained_model" / "model.safetensors"
    weights = load_file(str(model))
    key = next(k for k, v in weights.items() if v.is_floating_point() and v.numel() > 1)
    weights[key] = weights[key].clone()
    weights[key].view(-1)[0] = float("nan")
    save_file(weights, str(model))
    with pytest.raises(InputError, match=rf"model.safetensors: {key}: holds NaN or infinite values"):
        load_policy(copy)


@pytest.mark.parametrize("name", ["../../elsewhere", "/tmp", "link"])
def test_a_last_pointer_that_leads_outside_the_run_is_refused(copy: Path, tmp_path: Path, name: str) -> None:
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(copy / "checkpoints" / "000040", elsewhere)
    (copy / "checkpoints" / "link").symlink_to(elsewhere, target_is_directory=True)
    (copy / "checkpoints" / "last").write_text(name)
    with pytest.raises(InputError, match=rf"last: checkpoint: names '{name}', not a checkpoint folder of"):
        last_checkpoint(copy)
    (copy / "checkpoints" / "last").write_text("000040")
    assert last_checkpoint(copy) == copy / "checkpoints" / "000040"
    assert isinstance(load_policy(copy), torch.nn.Module)
