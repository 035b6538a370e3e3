"""Tiny DP3 / iDP3 configs and training runs for the policy tests (seconds on one CPU thread)."""

from __future__ import annotations

from pathlib import Path

from schemas.policy import DP3Config, IDP3Config, TrainConfig
from umigen.policy import make_config

TINY = {
    "num_points": 32,
    "down_dims": (16, 32),
    "horizon": 8,
    "n_action_steps": 4,
    "state_mlp_dims": (16, 16),
    "encoder_output_dim": 32,
    "diffusion_step_embed_dim": 16,
}


def tiny_dp3(**kw: object) -> DP3Config:
    return make_config("dp3", "cpu", **{**TINY, "encoder_dims": (16, 32, 64), **kw})


def tiny_idp3(**kw: object) -> IDP3Config:
    return make_config("idp3", "cpu", **{**TINY, "encoder_hidden_dim": 16, "num_stages": 2, **kw})


def tiny_train(uri: str, out_dir: Path, **kw: object) -> TrainConfig:
    fields = {
        "dataset": uri,
        "out_dir": out_dir,
        "policy": tiny_dp3(),
        "steps": 40,
        "batch_size": 16,
        "checkpoint_every": 20,
        "log_every": 10,
        "progress": False,
        "optimizer": {"lr": 1e-3, "warmup_steps": 5},
        "seed": 3,
    }
    return TrainConfig.model_validate({**fields, **kw})
