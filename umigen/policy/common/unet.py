"""The conditional 1-D UNet of Diffusion Policy / DP3, denoising an action sequence over time.

Shapes: ``sample`` (B, T, A) actions over the horizon T, ``timestep`` (B,) or scalar, ``global_cond``
(B, G) observation features. Each residual block is two Conv1d(kernel k) + GroupNorm + Mish blocks with
FiLM in between: ``x * scale + bias``, ``(scale, bias) = Linear(Mish([time_emb, global_cond]))``.

Inference calls the UNet ``num_inference_steps`` times with the same ``global_cond`` and a known list
of timesteps, so ``film`` computes every block's FiLM parameters for all steps at once (one Linear per
block instead of one per block per step) and ``denoise`` reuses them. The convolutions are
``common.conv``'s, which keep batch-1 inference off PyTorch's slow small-input CPU path.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

from umigen.policy.common.conv import Conv1d, ConvTranspose1d


class SinusoidalPosEmb(nn.Module):
    """(B,) timesteps to (B, dim) sin/cos features."""

    freqs: torch.Tensor  # buffer (dim // 2,)

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        freqs = torch.exp(torch.arange(half) * -(math.log(10000) / (half - 1)))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        emb = t.float()[:, None] * self.freqs[None, :]
        return torch.cat((emb.sin(), emb.cos()), dim=-1)


class Conv1dBlock(nn.Module):
    """Conv1d (same padding) → GroupNorm → Mish, on (B, C, T)."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.conv = Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2)
        self.norm = nn.GroupNorm(n_groups, c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.mish(self.norm(self.conv(x)))


class FiLMResBlock(nn.Module):
    """Residual block conditioned by FiLM; ``film`` (B, 2 C_out, 1) holds scale then bias."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel_size, n_groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel_size, n_groups)
        self.cond = nn.Linear(cond_dim, 2 * c_out)
        self.residual = Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.c_out = c_out

    def film(self, cond: torch.Tensor) -> torch.Tensor:
        """(..., cond_dim) → (..., 2 C_out, 1)."""
        return self.cond(nn.functional.mish(cond)).unsqueeze(-1)

    def forward(self, x: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        out = self.block1(x)
        out = torch.addcmul(film[:, self.c_out :], film[:, : self.c_out], out)
        return self.block2(out) + self.residual(x)


class ConditionalUnet1D(nn.Module):
    """``down_dims`` levels of two FiLM blocks (down-sampling by 2 between levels), two mid blocks and
    the mirrored up path with skip connections; the horizon must be divisible by 2^(levels-1)."""

    def __init__(
        self,
        action_dim: int,
        global_cond_dim: int,
        down_dims: Sequence[int],
        kernel_size: int,
        n_groups: int,
        step_embed_dim: int,
    ) -> None:
        super().__init__()
        dims = [action_dim, *down_dims]
        in_out = list(itertools.pairwise(dims))
        cond_dim = step_embed_dim + global_cond_dim
        self.step_encoder = nn.Sequential(
            SinusoidalPosEmb(step_embed_dim),
            nn.Linear(step_embed_dim, step_embed_dim * 4),
            nn.Mish(),
            nn.Linear(step_embed_dim * 4, step_embed_dim),
        )

        def block(c_in: int, c_out: int) -> FiLMResBlock:
            return FiLMResBlock(c_in, c_out, cond_dim, kernel_size, n_groups)

        # each stage (two residual blocks, then the resampling) in a ModuleList, which holds the weights,
        # and as a typed triple in down_stages / up_stages, which ``denoise`` runs
        self.down = nn.ModuleList()
        self.down_stages: list[tuple[FiLMResBlock, FiLMResBlock, nn.Module]] = []
        for i, (c_in, c_out) in enumerate(in_out):
            last = i == len(in_out) - 1
            sample = nn.Identity() if last else Conv1d(c_out, c_out, 3, 2, 1)
            self.down_stages.append((block(c_in, c_out), block(c_out, c_out), sample))
            self.down.append(nn.ModuleList(self.down_stages[-1]))
        self.mid = nn.ModuleList([block(dims[-1], dims[-1]), block(dims[-1], dims[-1])])
        self.up = nn.ModuleList()
        self.up_stages: list[tuple[FiLMResBlock, FiLMResBlock, nn.Module]] = []
        for c_in, c_out in reversed(in_out[1:]):
            up = ConvTranspose1d(c_in, c_in, 4, 2, 1)
            self.up_stages.append((block(c_out * 2, c_in), block(c_in, c_in), up))
            self.up.append(nn.ModuleList(self.up_stages[-1]))
        self.final = nn.Sequential(
            Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
            Conv1d(down_dims[0], action_dim, 1),
        )
        self.blocks: list[FiLMResBlock] = [m for m in self.modules() if isinstance(m, FiLMResBlock)]

    def film(self, timesteps: torch.Tensor, global_cond: torch.Tensor) -> list[torch.Tensor]:
        """FiLM parameters of every block: timesteps (K,) × global_cond (B, G) → per block (K, B, 2C, 1)."""
        k, b = timesteps.shape[0], global_cond.shape[0]
        t_emb = self.step_encoder(timesteps)
        cond = torch.cat([t_emb[:, None].expand(k, b, -1), global_cond[None].expand(k, b, -1)], dim=-1)
        return [blk.film(cond) for blk in self.blocks]

    def denoise(self, sample: torch.Tensor, films: Sequence[torch.Tensor]) -> torch.Tensor:
        """One UNet pass with precomputed FiLM parameters (one (B, 2C, 1) per block, in ``blocks`` order)."""
        params = iter(films)
        x = sample.transpose(1, 2)
        skips = []
        for res1, res2, down in self.down_stages:
            x = res2(res1(x, next(params)), next(params))
            skips.append(x)
            x = down(x)
        for res in self.mid:
            x = res(x, next(params))
        for res1, res2, up in self.up_stages:
            x = torch.cat((x, skips.pop()), dim=1)
            x = up(res2(res1(x, next(params)), next(params)))
        return self.final(x).transpose(1, 2)

    def forward(
        self, sample: torch.Tensor, timestep: torch.Tensor, global_cond: torch.Tensor
    ) -> torch.Tensor:
        """(B, T, A) noisy actions at timesteps (B,) → (B, T, A) prediction."""
        t = timestep.expand(sample.shape[0]) if timestep.ndim == 0 else timestep
        cond = torch.cat([self.step_encoder(t), global_cond], dim=-1)
        return self.denoise(sample, [blk.film(cond) for blk in self.blocks])
