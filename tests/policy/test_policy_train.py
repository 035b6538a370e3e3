"""Training, checkpoints (safetensors + JSON only), exact resume."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from schemas import InputError
from tests.policy.support import tiny_dp3, tiny_idp3, tiny_train
from umigen.policy import load_policy, train
from umigen.policy.checkpoint import training_wall_s
from umigen.policy.constants import CHECKPOINTS_DIR, TRAIN_LOG_FILE
from umigen.policy.data import TrainingData
from umigen.policy.factory import make_policy, make_processor


def _log(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / TRAIN_LOG_FILE).read_text().splitlines()]


def _obs(policy) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    n = policy.config.shape_meta.num_points
    return {
        "point_cloud": torch.rand(1, 2, n, 3, generator=g) * 0.3,
        "agent_pos": torch.rand(1, 2, 10, generator=g),
    }


def _mean_loss(policy, data: TrainingData) -> float:
    with torch.no_grad():
        return (
            sum(policy.compute_loss(data.batch(s), torch.Generator().manual_seed(s)).item() for s in range(8))
            / 8
        )


def test_loss_falls(toy_uri: str, trained: Path, tmp_path: Path) -> None:
    losses = [r["loss"] for r in _log(trained.parents[1])]
    assert [r["step"] for r in _log(trained.parents[1])] == [10, 20, 30, 40]
    assert losses[-1] < losses[0]
    config = tiny_train(toy_uri, tmp_path)
    data = TrainingData(config, make_processor(config.policy))
    fresh = make_policy(config.policy)
    fresh.normalizer.fit(data.limits(True))
    # same batches, same noise: the trained (EMA) policy denoises far better than its initialisation
    assert _mean_loss(load_policy(trained), data) < 0.6 * _mean_loss(fresh, data)


def test_checkpoints_are_laid_out(trained: Path) -> None:
    run = trained.parents[1]
    assert trained.name == "000040"
    assert (run / CHECKPOINTS_DIR / "last").read_text() == "000040"
    assert sorted(p.name for p in (run / CHECKPOINTS_DIR).iterdir()) == ["000020", "000040", "last"]
    files = sorted(str(p.relative_to(trained)) for p in trained.rglob("*") if p.is_file())
    assert files == [
        "pretrained_model/config.json",
        "pretrained_model/model.safetensors",
        "pretrained_model/train_config.json",
        "training_state/model.safetensors",
        "training_state/optimizer_state.safetensors",
        "training_state/training_step.json",
    ]
    config = json.loads((trained / "pretrained_model/config.json").read_text())
    assert config["format"] == "umigen-policy/1"
    assert config["policy"]["points"]["source_points"] == 96
    weights = load_file(str(trained / "pretrained_model/model.safetensors"))
    assert "normalizer.fields.action.scale" in weights


def test_reloaded_checkpoint_gives_identical_actions(trained: Path) -> None:
    a, b = load_policy(trained), load_policy(trained.parents[1])  # checkpoint dir or run dir
    obs = _obs(a)
    out_a = a.predict_action(obs, torch.Generator().manual_seed(5))
    out_b = b.predict_action(obs, torch.Generator().manual_seed(5))
    torch.testing.assert_close(out_a, out_b, rtol=0, atol=0)
    assert not torch.allclose(a.normalizer.fields["action"].scale, torch.ones(10))  # fitted, then saved


def test_resume_continues_from_the_saved_step_exactly(toy_uri: str, trained: Path, tmp_path: Path) -> None:
    run = tmp_path / "resumed"
    shutil.copytree(trained.parents[1] / CHECKPOINTS_DIR / "000020", run / CHECKPOINTS_DIR / "000020")
    (run / CHECKPOINTS_DIR / "last").write_text("000020")
    final = train(tiny_train(toy_uri, run))
    assert [r["step"] for r in _log(run)] == [30, 40]  # only the steps after 20 ran
    ref = load_file(str(trained / "training_state/model.safetensors"))
    got = load_file(str(final / "training_state/model.safetensors"))
    for key in ref:
        torch.testing.assert_close(got[key], ref[key], rtol=1e-4, atol=1e-5)
    assert train(tiny_train(toy_uri, run)) == final  # nothing left to do
    # the training time adds up over the runs: the copied checkpoint's, then this run's
    first = training_wall_s(run / CHECKPOINTS_DIR / "000020")
    assert first == training_wall_s(trained.parents[1] / CHECKPOINTS_DIR / "000020") > 0
    assert training_wall_s(final) > first


def test_resume_refuses_a_different_run(toy_uri: str, trained: Path, tmp_path: Path) -> None:
    run = trained.parents[1]
    with pytest.raises(InputError, match="already holds checkpoints"):
        train(tiny_train(toy_uri, run, resume=False))
    with pytest.raises(InputError, match="differs from this run's policy config"):
        train(tiny_train(toy_uri, run, policy=tiny_dp3(n_action_steps=3)))


def test_idp3_trains_on_camera_frame_clouds(toy_uri: str, tmp_path: Path) -> None:
    policy = tiny_idp3(depth_range_m=(0.05, 1.0))
    ckpt = train(tiny_train(toy_uri, tmp_path, policy=policy, steps=4, checkpoint_every=4))
    loaded = load_policy(ckpt)
    assert loaded.config.type == "idp3" and loaded.config.points.frame == "cam"


def test_loading_refuses_pickles(trained: Path, tmp_path: Path) -> None:
    bad = tmp_path / "pickled"
    bad.mkdir()
    shutil.copy(trained / "pretrained_model/config.json", bad / "config.json")
    torch.save({"w": torch.zeros(1)}, bad / "model.pt")
    with pytest.raises(InputError, match="refusing to load a pickle"):
        load_policy(bad)
    with pytest.raises(InputError, match="refusing to load a pickle"):
        load_policy(bad / "model.pt")


def test_loading_refuses_unknown_keys(trained: Path, tmp_path: Path) -> None:
    ckpt = tmp_path / "ckpt"
    shutil.copytree(trained / "pretrained_model", ckpt)
    weights = load_file(str(ckpt / "model.safetensors"))
    save_file({**weights, "extra.weight": torch.zeros(2)}, str(ckpt / "model.safetensors"))
    with pytest.raises(InputError, match=r"unexpected \['extra.weight'\]"):
        load_policy(ckpt)
    config = json.loads((ckpt / "config.json").read_text())
    config["policy"]["surprise"] = 1
    (ckpt / "config.json").write_text(json.dumps(config))
    with pytest.raises(
        InputError, match=r"config\.json: policy\.dp3\.surprise: Extra inputs are not permitted"
    ):
        load_policy(ckpt)
