"""Exponential moving average of a model's weights, diffusion_policy's schedule.

``decay(step) = clamp(1 - (1 + step / inv_gamma) ** -power, min_value, max_value)``, so the average starts
as a copy and slowly stiffens. Buffers (the normaliser) are copied, not averaged.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from schemas.policy import EMAConfig


class EMA:
    """The averaged copy ``model`` of a module being trained; ``step`` counts updates so far."""

    def __init__(self, source: nn.Module, config: EMAConfig) -> None:
        self.config = config
        self.model = copy.deepcopy(source).eval().requires_grad_(False)
        self.step = 0

    def decay(self) -> float:
        c = self.config
        value = 1.0 - (1.0 + self.step / c.inv_gamma) ** -c.power
        return max(c.min_value, min(value, c.max_value))

    @torch.no_grad()
    def update(self, source: nn.Module) -> None:
        d = self.decay()
        ema_params = list(self.model.parameters())
        src_params = [p.detach() for p in source.parameters()]
        torch._foreach_mul_(ema_params, d)
        torch._foreach_add_(ema_params, src_params, alpha=1.0 - d)
        for b_ema, b_src in zip(self.model.buffers(), source.buffers(), strict=True):
            b_ema.copy_(b_src)
        self.step += 1
