"""1-D convolutions that run as one matrix product on small inputs (CPU inference with batch 1).

For a (B, C, T) input with few output rows B·T_out — one action chunk being denoised — PyTorch's CPU
convolution falls back to a slow im2col path, several times slower than ``unfold`` + one ``linear``
(``docs/performance.md``). Above ``SMALL_ROWS`` rows (training batches) the ordinary convolution is
used. Both paths compute the same function and both are differentiable;
the weights keep ``nn.Conv1d`` / ``nn.ConvTranspose1d`` layouts, so checkpoints do not depend on this.
"""

from __future__ import annotations

import torch
from torch import nn

SMALL_ROWS = 128


class Conv1d(nn.Conv1d):
    """``nn.Conv1d`` (groups 1, dilation 1, zero padding given in samples); im2col + ``linear`` on small
    inputs."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if isinstance(self.padding, str):  # "same" or "valid"
            return super().forward(x)
        (k,), (s,), (p,) = self.kernel_size, self.stride, self.padding
        b, _, t = x.shape
        t_out = (t + 2 * p - k) // s + 1
        if b * t_out > SMALL_ROWS or self.groups != 1 or self.dilation != (1,):
            return super().forward(x)
        if k == 1 and s == 1 and p == 0:
            cols = x.transpose(1, 2).reshape(b * t, -1)
        else:
            cols = nn.functional.pad(x, (p, p)).unfold(2, k, s).transpose(1, 2).reshape(b * t_out, -1)
        out = nn.functional.linear(cols, self.weight.view(self.out_channels, -1), self.bias)
        return out.view(b, t_out, -1).transpose(1, 2)


class ConvTranspose1d(nn.ConvTranspose1d):
    """``nn.ConvTranspose1d`` (groups 1, no output padding); on small inputs one matrix product
    followed by an overlap-add (``fold``)."""

    def forward(self, x: torch.Tensor, output_size: list[int] | None = None) -> torch.Tensor:
        assert not isinstance(self.padding, str), "nn.ConvTranspose1d keeps its padding as numbers"
        (k,), (s,), (p,) = self.kernel_size, self.stride, self.padding
        b, c_in, t = x.shape
        ordinary = output_size is not None or self.output_padding != (0,) or self.dilation != (1,)
        if b * t > SMALL_ROWS or self.groups != 1 or ordinary:
            return super().forward(x, output_size)
        length = (t - 1) * s + k
        cols = x.transpose(1, 2).reshape(b * t, c_in) @ self.weight.view(c_in, -1)  # (B·T, C_out·k)
        cols = cols.view(b, t, -1).transpose(1, 2)
        out = nn.functional.fold(cols, output_size=(1, length), kernel_size=(1, k), stride=(1, s))
        out = out.view(b, self.out_channels, length)[:, :, p : length - p]
        return out if self.bias is None else out + self.bias[:, None]
