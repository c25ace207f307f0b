"""Layers of the rotation-invariant trunk (Kidnapped Radar, Saftescu et al. 2020).

Feature maps are ``(N, C, H, W)`` with ``H`` = azimuth rows and ``W`` = range columns, as
a polar scan is ``(n_azimuths, n_range_bins)``. A rotation of the vehicle is a circular
shift along ``H``: every layer here pads circularly along azimuth and with zeros along
range, so each is equivariant to azimuth shifts (any shift for stride 1, even shifts for
the stride-2 blur), and :class:`AzimuthMaxPool` turns equivariance into invariance.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def circular_rows(x: torch.Tensor, start: int, stop: int) -> torch.Tensor:
    """Rows ``start .. stop - 1`` of ``(N, C, H, W)``, indices taken modulo ``H``."""
    n_rows = x.shape[-2]
    if 0 <= start and stop <= n_rows:
        return x[..., start:stop, :]  # no wrap: a view, no copy
    if stop - start > n_rows:  # more than one turn: gather each row (rare: tiny inputs)
        rows = torch.arange(start, stop, device=x.device) % n_rows
        return x.index_select(-2, rows)
    # at most one wrap: two slices (far cheaper than a gather on a CPU)
    first = start % n_rows
    last = first + (stop - start)
    if last <= n_rows:
        return x[..., first:last, :]
    return torch.cat([x[..., first:, :], x[..., : last - n_rows, :]], dim=-2)


class PolarConv2d(nn.Conv2d):
    """``Conv2d`` with 'same' output size, circular padding along azimuth, zeros along range.

    Shape: ``(N, C_in, H, W) -> (N, C_out, H, W)`` for an odd ``kernel_size``. The bulk is
    one zero-padded convolution; only the ``kernel_size // 2`` rows at each azimuth end,
    whose windows wrap around, are recomputed from the wrapped rows (cheaper than copying
    the whole padded input on a CPU).
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3) -> None:
        if kernel_size % 2 != 1:
            raise ValueError(f"kernel_size must be odd, got {kernel_size}")
        half = kernel_size // 2
        super().__init__(in_channels, out_channels, kernel_size, padding=half)
        self.half_kernel = half  # not ``half``: that is nn.Module's float16 cast

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, n_az = self.half_kernel, x.shape[-2]
        if not h:
            return super().forward(x)
        if n_az <= 2 * h:  # every row wraps: convolve the circularly padded rows
            return self._valid_rows(x, -h, n_az + h)
        top = self._valid_rows(x, -h, 2 * h)
        bottom = self._valid_rows(x, n_az - 2 * h, n_az + h)
        if torch.is_grad_enabled():  # training: no in-place writes, for a cheap backward
            return torch.cat([top, self._valid_rows(x, 0, n_az), bottom], dim=-2)
        out = super().forward(x)
        out[..., :h, :] = top
        out[..., n_az - h :, :] = bottom
        return out

    def _valid_rows(self, x: torch.Tensor, start: int, stop: int) -> torch.Tensor:
        """Convolution without azimuth padding of input rows ``start .. stop - 1`` (mod H)."""
        rows = circular_rows(x, start, stop)
        return F.conv2d(rows, self.weight, self.bias, padding=(0, self.half_kernel))


def max2x2_stride1(x: torch.Tensor) -> torch.Tensor:
    """2x2 max-pool with stride 1 and 'same' size: ``out[i, j] = max x[i:i+2, j:j+2]``.

    The row after the last is the first (circular azimuth); past the last range column
    the window is cut (equal to -inf padding, and to zero padding after a ReLU).
    Two exact implementations: elementwise maxima written into one output (fastest
    forward, for inference) and ``max_pool2d`` on a padded copy (its backward is far
    cheaper, for training).
    """
    if torch.is_grad_enabled() and x.requires_grad:
        padded = F.pad(torch.cat([x, x[..., :1, :]], dim=-2), (0, 1, 0, 0), mode="replicate")
        return F.max_pool2d(padded, kernel_size=2, stride=1)
    rows = torch.maximum(x, circular_rows(x, 1, x.shape[-2] + 1))
    out = torch.empty_like(rows)
    torch.maximum(rows[..., :-1], rows[..., 1:], out=out[..., :-1])
    out[..., -1] = rows[..., -1]
    return out


def binomial_kernel(size: int) -> torch.Tensor:
    """``(size, size)`` normalised binomial blur, e.g. size 3 = outer([1, 2, 1]) / 16."""
    row = torch.tensor([math.comb(size - 1, k) for k in range(size)], dtype=torch.float64)
    kernel = torch.outer(row, row)
    return (kernel / kernel.sum()).float()


class BlurPool2d(nn.Module):
    """Anti-aliased downsampling by 2 (Zhang 2019, 'MaxBlurPool'), polar padding.

    A 2x2 max-pool with stride 1 (:func:`max2x2_stride1`), then a binomial blur of ``blur_size``
    taps applied with stride 2 (circular along azimuth, zeros along range).
    Shape: ``(N, C, H, W) -> (N, C, H / 2, ceil(W / 2))``; ``H`` must be even, so that a
    circular shift by ``2 s`` rows in the input shifts the output by exactly ``s`` rows.
    """

    kernel: torch.Tensor  # a buffer (register_buffer)

    def __init__(self, channels: int, blur_size: int = 3) -> None:
        super().__init__()
        if blur_size % 2 != 1:
            raise ValueError(f"blur_size must be odd, got {blur_size}")
        self.channels = channels
        self.half_kernel = blur_size // 2  # not ``half``: that is nn.Module's float16 cast
        kernel = binomial_kernel(blur_size)[None, None].repeat(channels, 1, 1, 1)
        self.register_buffer("kernel", kernel, persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-2] % 2:
            raise ValueError(f"BlurPool2d needs an even number of azimuth rows, got {x.shape}")
        h, c, n_az = self.half_kernel, self.channels, x.shape[-2]
        x = max2x2_stride1(x)
        # output row j reads input rows 2j - h .. 2j + h: the first and last few wrap around
        n_top = (h + 1) // 2
        first_bottom = max(n_top, -(-(n_az - h) // 2))
        if torch.is_grad_enabled():  # training: no in-place writes, for a cheap backward
            parts = [(0, n_top), (n_top, first_bottom), (first_bottom, n_az // 2)]
            return torch.cat([self._rows(x, lo, hi) for lo, hi in parts if lo < hi], dim=-2)
        out = F.conv2d(x, self.kernel, stride=2, padding=h, groups=c)
        for lo, hi in ((0, n_top), (first_bottom, n_az // 2)):
            if lo < hi:
                out[..., lo:hi, :] = self._rows(x, lo, hi)
        return out

    def _rows(self, x: torch.Tensor, lo: int, hi: int) -> torch.Tensor:
        """Output rows ``lo .. hi - 1`` from the (circularly indexed) input rows they read."""
        h = self.half_kernel
        slab = circular_rows(x, 2 * lo - h, 2 * (hi - 1) + h + 1)
        return F.conv2d(slab, self.kernel, stride=2, padding=(0, h), groups=self.channels)


class AzimuthMaxPool(nn.Module):
    """Max over the whole azimuth axis: ``(N, C, H, W) -> (N, C, 1, W)``, rotation invariant."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.amax(dim=-2, keepdim=True)
