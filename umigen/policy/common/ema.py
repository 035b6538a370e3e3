"""Exponential moving average of a model's weights, diffusion_policy's schedule.

``decay(step) = clamp(1 - (1 + step / inv_gamma) ** -power, min_value, max_value)``, so the average starts
as a copy and slowly stiffens. Buffers (the normaliser) are copied, not averaged.

The parameter and buffer lists of both models are taken once, when the average is made: an update is
then two fused ``foreach`` calls over them (rebuilding the lists from ``parameters()`` every step cost
more than the arithmetic). Moving or loading the source afterwards (``.to``, ``load_state_dict``) keeps
its tensors, so the lists stay valid.
"""

from __future__ import annotations

import copy
from typing import Generic, TypeVar

import torch
from torch import nn

from schemas.policy import EMAConfig

ModuleT = TypeVar("ModuleT", bound=nn.Module)


class EMA(Generic[ModuleT]):
    """The averaged copy ``model`` of ``source``, the module being trained; ``step`` counts updates."""

    def __init__(self, source: ModuleT, config: EMAConfig) -> None:
        self.config = config
        self.model = copy.deepcopy(source).eval().requires_grad_(False)
        self.step = 0
        self._params: list[torch.Tensor] = list(self.model.parameters())
        self._source_params = [p.detach() for p in source.parameters()]
        self._buffers = list(self.model.buffers())
        self._source_buffers = list(source.buffers())

    def decay(self) -> float:
        c = self.config
        value = 1.0 - (1.0 + self.step / c.inv_gamma) ** -c.power
        return max(c.min_value, min(value, c.max_value))

    @torch.no_grad()
    def update(self) -> None:
        """One step towards the source: ``ema = decay * ema + (1 - decay) * source``."""
        # torch's fused list ops (what its optimisers use) have no public name
        torch._foreach_lerp_(self._params, self._source_params, 1.0 - self.decay())  # pyright: ignore[reportPrivateImportUsage]
        if self._buffers:
            torch._foreach_copy_(self._buffers, self._source_buffers)  # pyright: ignore[reportPrivateImportUsage]
        self.step += 1
