"""A toy policy, whole in this one file: the worked example of docs/extending.md.

Its config (``ToyConfig``, registered by name), its model (``ToyPolicy``: the shared diffusion UNet
conditioned on a mean-pooled linear point encoder) and its preprocessing (``make_processor``: random
points, no crop) are all the factory, training, checkpoints and ``umigen train --policy toy`` need.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import torch
from torch import nn

from schemas.policy import DiffusionPolicyConfig, PolicyPreset, Preset, register_policy
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.common.points import CloudProcessor


@register_policy("toy")
class ToyConfig(DiffusionPolicyConfig):
    """The shared fields, with presets small enough to train in seconds."""

    presets: ClassVar[dict[Preset, PolicyPreset]] = {
        "published": PolicyPreset(num_points=512, fields={"down_dims": (64, 128)}),
        "cpu": PolicyPreset(num_points=32, fields={"down_dims": (16, 32), "horizon": 8, "n_action_steps": 4}),
    }
    type: Literal["toy"] = "toy"


class MeanPointEncoder(nn.Module):
    """(M, N, C) clouds → (M, out_dim): a linear map of every point, averaged over the N points."""

    def __init__(self, in_channels: int, out_dim: int) -> None:
        super().__init__()
        self.linear = nn.Linear(in_channels, out_dim)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.linear(points).mean(dim=1)


class ToyPolicy(Diffusion3DPolicy):
    def __init__(self, config: ToyConfig) -> None:
        meta = config.shape_meta
        super().__init__(config, MeanPointEncoder(meta.point_channels, config.encoder_output_dim))


def make_processor(config: ToyConfig) -> CloudProcessor:
    meta = config.shape_meta
    return CloudProcessor([], meta.num_points, meta.point_channels, sampling="random")
