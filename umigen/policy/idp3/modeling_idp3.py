"""iDP3's model: a multi-stage PointNet on camera-frame clouds.

``conv_in`` (C → h), then ``num_stages`` stages, each a point-wise Conv1d (h → h) + ReLU whose output is
joined with its max-pooled global feature and mixed by a Conv1d (2h → h) + ReLU; the stages' outputs are
concatenated, projected by ``conv_out`` (stages·h → out) and max-pooled. Points (M, N, C) → (M, out).
"""

from __future__ import annotations

import torch
from torch import nn

from schemas.policy import IDP3Config
from umigen.policy.common.diffusion import Diffusion3DPolicy


class MultiStagePointEncoder(nn.Module):
    """(M, N, C) clouds → (M, out_dim) features, invariant to the order of the N points."""

    def __init__(self, in_channels: int, hidden: int, stages: int, out_dim: int) -> None:
        super().__init__()
        self.conv_in = nn.Conv1d(in_channels, hidden, 1)
        self.local = nn.ModuleList(nn.Conv1d(hidden, hidden, 1) for _ in range(stages))
        self.mix = nn.ModuleList(nn.Conv1d(2 * hidden, hidden, 1) for _ in range(stages))
        self.conv_out = nn.Conv1d(hidden * stages, out_dim, 1)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        y = nn.functional.relu(self.conv_in(points.transpose(1, 2)))
        stage_outputs = []
        for local, mix in zip(self.local, self.mix, strict=True):
            y = nn.functional.relu(local(y))
            y = nn.functional.relu(mix(torch.cat([y, y.amax(dim=-1, keepdim=True).expand_as(y)], dim=1)))
            stage_outputs.append(y)
        return self.conv_out(torch.cat(stage_outputs, dim=1)).amax(dim=-1)


class IDP3Policy(Diffusion3DPolicy):
    """iDP3: ``MultiStagePointEncoder`` + state MLP as the condition of the FiLM UNet."""

    def __init__(self, config: IDP3Config) -> None:
        encoder = MultiStagePointEncoder(
            config.shape_meta.point_channels,
            config.encoder_hidden_dim,
            config.num_stages,
            config.encoder_output_dim,
        )
        super().__init__(config, encoder)
