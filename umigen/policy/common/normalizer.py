"""Per-dimension min-max normalisation to [-1, 1], held as buffers so it is saved with the weights.

Fields: ``action`` (A,), ``agent_pos`` (S,) and, when configured, ``point_cloud`` (3,) acting on xyz only.
``normalize(x) = x * scale + offset`` over the last axis. A dimension whose range is below ``range_eps``
maps to 0 (diffusion_policy's ``limits`` mode).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

OUT_MIN, OUT_MAX = -1.0, 1.0
RANGE_EPS = 1e-4


class _Affine(nn.Module):
    scale: torch.Tensor  # buffers (dim,): normalised = x * scale + offset
    offset: torch.Tensor

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("scale", torch.ones(dim))
        self.register_buffer("offset", torch.zeros(dim))


class Normalizer(nn.Module):
    """Min-max normaliser of named fields, each acting on the first ``dim`` channels of its last axis."""

    def __init__(self, dims: dict[str, int]) -> None:
        super().__init__()
        self.fields = nn.ModuleDict({name: _Affine(dim) for name, dim in dims.items()})

    def fit(self, limits: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """Set every field from its per-dimension ``(min, max)``; a field left out is an error."""
        missing = set(self.fields) - set(limits)
        if missing:
            raise ValueError(f"normaliser limits missing for {sorted(missing)}")
        for name, (lo, hi) in limits.items():
            field = self._field(name)
            lo_t = torch.as_tensor(np.asarray(lo), dtype=torch.float32)
            span = torch.as_tensor(np.asarray(hi), dtype=torch.float32) - lo_t
            if lo_t.shape != field.scale.shape:
                raise ValueError(
                    f"normaliser {name}: limits of shape {tuple(lo_t.shape)}, expected {field.scale.shape}"
                )
            flat = span < RANGE_EPS
            scale = (OUT_MAX - OUT_MIN) / torch.where(flat, torch.ones_like(span), span)
            offset = OUT_MIN - scale * lo_t
            field.scale.copy_(torch.where(flat, torch.ones_like(scale), scale))
            field.offset.copy_(torch.where(flat, (OUT_MAX + OUT_MIN) / 2 - lo_t, offset))

    def has(self, name: str) -> bool:
        return name in self.fields

    def _field(self, name: str) -> _Affine:
        field = self.fields[name]
        assert isinstance(field, _Affine), "Normalizer.fields holds _Affine modules only"
        return field

    def normalize(self, name: str, x: torch.Tensor) -> torch.Tensor:
        field = self._field(name)
        d = field.scale.shape[0]
        if x.shape[-1] == d:
            return x * field.scale + field.offset
        return torch.cat([x[..., :d] * field.scale + field.offset, x[..., d:]], dim=-1)

    def unnormalize(self, name: str, x: torch.Tensor) -> torch.Tensor:
        field = self._field(name)
        d = field.scale.shape[0]
        if x.shape[-1] == d:
            return (x - field.offset) / field.scale
        return torch.cat([(x[..., :d] - field.offset) / field.scale, x[..., d:]], dim=-1)
