"""The 13-convolution VGG-16 trunk (Simonyan & Zisserman 2015), defined here, no weights.

As for NetVLAD (Arandjelovic et al. 2016) the trunk is cropped at conv5_3, before its
ReLU: four downsampling stages (after blocks 1-4), so the total stride is 16 along both
axes. Two variants:

- ``vanilla``: 3x3 convolutions with zero padding, 2x2 max-pool with stride 2. Output
  ``(N, C, H // 16, W // 16)``.
- ``kradar`` (Kidnapped Radar): 3x3 convolutions padded circularly along azimuth and
  with zeros along range, anti-aliased :class:`~lookaround.represent.layers.BlurPool2d`
  downsampling, then a max over the whole azimuth axis. Output ``(N, C, 1, ceil(W / 16))``,
  the same for every circular shift of the input rows by a multiple of 16; the number of
  azimuth rows ``H`` must be a multiple of 16.

``width`` multiplies every channel count: 1.0 is the paper's VGG-16 (64 ... 512 channels),
the library default 0.25 (16 ... 128 channels) costs about 1/16 of the arithmetic, which
makes CPU training and inference practical (see ``docs/represent.md``).
"""

from __future__ import annotations

import torch
from torch import nn

from lookaround.core.errors import InputError
from lookaround.represent.config import DEFAULT_WIDTH, TOTAL_STRIDE, Variant
from lookaround.represent.layers import AzimuthMaxPool, BlurPool2d, PolarConv2d

VGG16_BLOCKS = ((64, 64), (128, 128), (256, 256, 256), (512, 512, 512), (512, 512, 512))


def block_channels(width: float) -> tuple[tuple[int, ...], ...]:
    """Channel counts of the five blocks for a width multiplier (at least 1 channel each)."""
    if not (isinstance(width, (int, float)) and 0 < width <= 4):
        raise InputError(f"width must be a number in (0, 4], got {width!r}")
    return tuple(tuple(max(1, round(c * width)) for c in block) for block in VGG16_BLOCKS)


class VGG16Trunk(nn.Module):
    """VGG-16 conv1_1 ... conv5_3 on one-channel polar scans.

    Shape: ``(N, 1, H, W) -> (N, C, H', W')`` with ``C = out_channels``; see the module
    docstring for ``H', W'`` per variant.
    """

    def __init__(self, variant: Variant | str = Variant.KRADAR, width: float = DEFAULT_WIDTH):
        super().__init__()
        self.variant = Variant(variant)
        blocks = block_channels(width)
        layers: list[nn.Module] = []
        in_channels = 1
        for b, block in enumerate(blocks):
            for i, channels in enumerate(block):
                if self.variant is Variant.KRADAR:
                    layers.append(PolarConv2d(in_channels, channels, 3))
                else:
                    layers.append(nn.Conv2d(in_channels, channels, 3, padding=1))
                in_channels = channels
                last = b == len(blocks) - 1 and i == len(block) - 1
                if not last:  # cropped at conv5_3, before its ReLU
                    layers.append(nn.ReLU(inplace=True))
            if b < len(blocks) - 1:
                if self.variant is Variant.KRADAR:
                    layers.append(BlurPool2d(in_channels))
                else:
                    layers.append(nn.MaxPool2d(2, 2))
        if self.variant is Variant.KRADAR:
            layers.append(AzimuthMaxPool())
        self.features = nn.Sequential(*layers)
        self.out_channels = in_channels
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """He (Kaiming) normal initialisation for ReLU networks, zero biases."""
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
                if module.bias is not None:  # every conv here has one
                    nn.init.zeros_(module.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.variant is Variant.KRADAR and x.shape[-2] % TOTAL_STRIDE:
            raise InputError(
                f"kradar trunk needs a multiple of {TOTAL_STRIDE} azimuth rows, got {x.shape[-2]}"
            )
        return self.features(x)
