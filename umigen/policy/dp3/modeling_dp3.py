"""DP3's model: per-point MLP 3→64→128→256 (LayerNorm + ReLU), max-pool, Linear + LayerNorm → 64.

Input points (M, N, C), C = 3 (xyz) or 6 (xyz + rgb in [0, 1]), in the frame the config names; output
one feature vector (M, ``encoder_output_dim``) per cloud.
"""

from __future__ import annotations

import torch
from torch import nn

from schemas.policy import DP3Config
from umigen.policy.common.diffusion import Diffusion3DPolicy


class DP3PointEncoder(nn.Module):
    """(M, N, C) clouds → (M, out_dim) features, invariant to the order of the N points."""

    def __init__(self, in_channels: int, dims: tuple[int, ...], out_dim: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for d in dims:
            layers += [nn.Linear(in_channels, d), nn.LayerNorm(d), nn.ReLU()]
            in_channels = d
        self.mlp = nn.Sequential(*layers)
        self.projection = nn.Sequential(nn.Linear(in_channels, out_dim), nn.LayerNorm(out_dim))

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        # max with indices: its backward scatters into the arg-max points, amax's compares every point
        return self.projection(self.mlp(points).max(dim=1).values)


class DP3Policy(Diffusion3DPolicy):
    """DP3: ``DP3PointEncoder`` + state MLP as the condition of the FiLM UNet."""

    def __init__(self, config: DP3Config) -> None:
        encoder = DP3PointEncoder(
            config.shape_meta.point_channels, config.encoder_dims, config.encoder_output_dim
        )
        super().__init__(config, encoder)
