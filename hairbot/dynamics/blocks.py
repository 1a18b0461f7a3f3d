"""3D convolutional building blocks of the state autoencoder and the motion path (paper: appendix "Method
Implementation": "two 3D convolutional encoders with down-sampling"; "transposed convolutions with residual
connections instead of direct interpolation for up-sampling").

Layouts follow VQ-VAE-2 (Razavi et al. 2019) in 3D: an encoder is stride-2 4^3 convolutions (one per halving),
a 3^3 convolution, residual blocks and a ReLU; a decoder is a 3^3 convolution, residual blocks, a ReLU, then one
`UpBlock` (4^3 stride-2 transposed convolution + a residual block) per doubling, halving the width each time,
and a 1^3 output convolution. Every tensor is [B, C, X, Y, Z].
"""

from __future__ import annotations

import math

import torch
from torch import nn


class ResBlock(nn.Module):
    """x + conv1(relu(conv3(relu(x)))), width kept. [B, C, X, Y, Z] -> same."""

    def __init__(self, channels: int, hidden: int):
        super().__init__()
        self.body = nn.Sequential(
            nn.ReLU(),
            nn.Conv3d(channels, hidden, kernel_size=3, padding=1),
            nn.ReLU(),
            nn.Conv3d(hidden, channels, kernel_size=1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class Encoder(nn.Module):
    """Down-sampling by `factor` (a power of two): [B, C_in, V] -> [B, C_out, V / factor].

    Stride-2 convolution widths C_out / 2^(n-1), ..., C_out for n = log2(factor) halvings."""

    def __init__(self, in_channels: int, out_channels: int, factor: int, blocks: int, hidden: int):
        super().__init__()
        stages = int(round(math.log2(factor)))
        layers: list[nn.Module] = []
        width = in_channels
        for s in range(stages):
            nxt = out_channels // 2 ** (stages - 1 - s)
            layers += [nn.Conv3d(width, nxt, kernel_size=4, stride=2, padding=1), nn.ReLU()]
            width = nxt
        layers.append(nn.Conv3d(width, out_channels, kernel_size=3, padding=1))
        layers += [ResBlock(out_channels, hidden) for _ in range(blocks)]
        layers.append(nn.ReLU())
        self.layers = nn.Sequential(*layers)

    @property
    def first(self) -> nn.Conv3d:
        """The input convolution (the one whose input width a motion-path copy changes)."""
        return self.layers[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


class UpBlock(nn.Module):
    """Doubling by a 4^3 stride-2 transposed convolution, then a residual block: [B, C_in, V] -> [B, C_out, 2V]."""

    def __init__(self, in_channels: int, out_channels: int, hidden: int):
        super().__init__()
        self.up = nn.ConvTranspose3d(in_channels, out_channels, kernel_size=4, stride=2, padding=1)
        self.res = ResBlock(out_channels, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.res(self.up(torch.relu(x)))


class Decoder(nn.Module):
    """Up-sampling by `factor`: [B, C_in, V] -> [B, C_out, V * factor] (module docstring).

    Widths: `width` at V, halved at every doubling; residual hidden width halved alongside (at least 1)."""

    def __init__(self, in_channels: int, out_channels: int, width: int, factor: int, blocks: int, hidden: int):
        super().__init__()
        stages = int(round(math.log2(factor)))
        self.stem = nn.Sequential(
            nn.Conv3d(in_channels, width, kernel_size=3, padding=1),
            *[ResBlock(width, hidden) for _ in range(blocks)],
        )
        ups = []
        for s in range(stages):
            ups.append(UpBlock(width // 2**s, width // 2 ** (s + 1), max(hidden // 2 ** (s + 1), 1)))
        self.ups = nn.Sequential(*ups)
        self.out = nn.Conv3d(width // 2**stages, out_channels, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(torch.relu(self.ups(self.stem(x))))


def zero_conv(in_channels: int, out_channels: int) -> nn.Conv3d:
    """A 1x1x1 convolution with zero weight and bias (ControlNet's "zero convolution")."""
    conv = nn.Conv3d(in_channels, out_channels, kernel_size=1)
    nn.init.zeros_(conv.weight)
    nn.init.zeros_(conv.bias)
    return conv
