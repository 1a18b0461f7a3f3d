"""3D attention-based fusion of state and motion features (paper: "Dynamics: Action-conditioned State Editing":
"a 3D attention-based feature fusion mechanism ... to integrate state and motion features at fine-grained voxel
level"; the figure's otimes).

The paper does not say which attention. Chosen here: voxel-aligned neighbourhood cross-attention. Every state
voxel is a query; it attends to the motion features of the window^3 voxels centred on it (3^3 by default), with
multi-head dot products and a learned bias per head and offset (relative position):

    q = Wq n(h), k = Wk n(c), v = Wv n(c)                    # [B, C, X, Y, Z]; n: GroupNorm(1, C)
    a[o] = softmax_o(<q(p), k(p + o)> / sqrt(C/H) + bias[o])  # per head, over offsets o in the window
    out(p) = Wo sum_o a[o] v(p + o) + c(p)                   # [B, C, X, Y, Z]

Offsets that leave the grid are masked out (the centre never is). Why local: global attention over V1 = 16 x 16
x 32 = 8192 voxels holds 8192^2 weights per head and sample (256 MiB in fp32; 8 heads, batch 8: 16 GiB), while
the comb acts locally: motion reaches a voxel from its neighbours, and the two levels (V1, V2) give a window of
3 x 4 = 12 and 3 x 8 = 24 fine voxels. Memory here is O(B H window^3 V) for the weights plus a few [B, C, V]
(the window's shifted keys and values are views of one padded tensor, never gathered into [B, C, window^3, V]).
Per-voxel channel gating was the other candidate: cheaper but blind to the neighbours.
"""

from __future__ import annotations

import itertools
import math

import torch
import torch.nn.functional as F
from torch import nn


class VoxelCrossAttention(nn.Module):
    """State features [B, C, X, Y, Z] attend to motion features [B, C, X, Y, Z] in a window^3 neighbourhood."""

    def __init__(self, channels: int, heads: int, window: int = 3):
        super().__init__()
        if channels % heads or window % 2 == 0:
            raise ValueError(f"VoxelCrossAttention: heads {heads} must divide {channels} and window {window} be odd")
        self.heads, self.window = heads, window
        self.norm_state = nn.GroupNorm(1, channels)
        self.norm_motion = nn.GroupNorm(1, channels)
        self.query = nn.Conv3d(channels, channels, kernel_size=1)
        self.key = nn.Conv3d(channels, channels, kernel_size=1)
        self.value = nn.Conv3d(channels, channels, kernel_size=1)
        self.out = nn.Conv3d(channels, channels, kernel_size=1)
        self.bias = nn.Parameter(torch.zeros(heads, window**3))  # [H, W^3] per-offset bias
        self.offsets = list(itertools.product(range(window), repeat=3))

    def forward(self, state: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
        """state, motion [B, C, X, Y, Z] -> fused [B, C, X, Y, Z] (module docstring)."""
        b, c, x, y, z = state.shape
        h = self.heads
        pad = self.window // 2
        q = self.query(self.norm_state(state)).view(b, h, c // h, x, y, z) / math.sqrt(c // h)
        m = self.norm_motion(motion)
        k = F.pad(self.key(m), (pad,) * 6)  # [B, C, X + 2p, Y + 2p, Z + 2p]
        v = F.pad(self.value(m), (pad,) * 6)
        inside = F.pad(state.new_ones(1, 1, x, y, z), (pad,) * 6)  # [1, 1, ...] 1 inside the grid

        def window(t: torch.Tensor, o: tuple[int, int, int]) -> torch.Tensor:
            return t[:, :, o[0] : o[0] + x, o[1] : o[1] + y, o[2] : o[2] + z]

        logits = []
        for i, o in enumerate(self.offsets):
            dot = (q * window(k, o).view(b, h, c // h, x, y, z)).sum(2)  # [B, H, X, Y, Z]
            dot = dot + self.bias[:, i].view(1, h, 1, 1, 1)
            logits.append(dot.masked_fill(window(inside, o) == 0, float("-inf")))
        weights = torch.softmax(torch.stack(logits, dim=2), dim=2)  # [B, H, W^3, X, Y, Z]
        fused = state.new_zeros(b, h, c // h, x, y, z)
        for i, o in enumerate(self.offsets):
            fused = fused + weights[:, :, i, None] * window(v, o).view(b, h, c // h, x, y, z)
        return self.out(fused.view(b, c, x, y, z)) + motion
