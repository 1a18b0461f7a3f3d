"""The V-UNet baseline (paper: appendix "Method Implementation", "V-UNet Baseline"; Table I): the state and the
volumetric motion map in, the next state out, through a 4-level UNet trained from scratch (no pre-training).

    s_0 = S_0(x)                       # [B, C_0, V0]      3^3 convolution of the state (occupancy, orientation)
    m_0 = M_0(motion)                  # [B, C_0, V0]      1^3 convolution of the 2K map channels (mixes poses)
    for l = 1 .. L:                    # V_l = V0 / 2^l    (paper: L = 4, 64 x 64 x 128 -> 4 x 4 x 8)
        s_l = D^s_l(s_{l-1})           # [B, C_l, V_l]     stride-2 4^3 convolution + residual block
        m_l = D^m_l(m_{l-1})           # [B, C_l, V_l]     the motion stream, same layout
        s_l = s_l + W_l F_l(s_l, m_l)  #                   attention fusion (`VoxelCrossAttention`), every level
                                       #                   l >= first_fused_level + 1 (paper: all but the first)
    u_L = J_L([s_L, m_L])              # [B, C_L, V_L]     1^3 convolution of both streams + residual block
    for l = L .. 1:
        u_{l-1} = U_l(u_l)             # [B, C_{l-1}, V_{l-1}]  4^3 stride-2 transposed convolution + residual
        u_{l-1} = J_{l-1}([u_{l-1}, s_{l-1}, m_{l-1}])  # skips of both streams (1^3 convolution)
    y = O(relu(u_0))                   # [B, 4, V0]        occupancy logit, orientation (normalised, sign-canonical)

The paper names the levels, the fusion placement, the skips of both streams and the up-sampling; the widths,
the 1^3 joins J and the residual projection W of the fusion are ours. Residual blocks are 3^3 with hidden width
C / 2 (at least 1). Losses as ours (`hair_losses`: focal + soft Dice, symmetric orientation L1; no commitment).
"""

from __future__ import annotations

import torch
from torch import nn

from hairbot.dynamics.autoencoder import (
    STATE_CHANNELS,
    StateOutput,
    output_from_channels,
    targets_from_inputs,
    volume_inputs,
)
from hairbot.dynamics.baseline_config import VUNetConfig
from hairbot.dynamics.blocks import ResBlock, UpBlock
from hairbot.dynamics.fusion import VoxelCrossAttention
from hairbot.dynamics.losses import LossConfig, hair_losses
from hairbot.dynamics.network import VolumetricNetwork
from hairbot.errors import ConfigError
from hairbot.state.grid import HairState


def _down(in_channels: int, out_channels: int) -> nn.Sequential:
    """One halving: [B, C_in, V] -> [B, C_out, V / 2] (stride-2 4^3 convolution, ReLU, residual block)."""
    return nn.Sequential(
        nn.Conv3d(in_channels, out_channels, kernel_size=4, stride=2, padding=1),
        nn.ReLU(),
        ResBlock(out_channels, max(out_channels // 2, 1)),
    )


def _join(in_channels: int, out_channels: int) -> nn.Sequential:
    """Skips and decoder features concatenated -> [B, C_out, V] (ReLU, 1^3 convolution)."""
    return nn.Sequential(nn.ReLU(), nn.Conv3d(in_channels, out_channels, kernel_size=1))


class VUNetDynamics(VolumetricNetwork):
    """The V-UNet baseline (module docstring)."""

    display_name = "v-unet"

    def __init__(self, config: VUNetConfig):
        super().__init__()
        self.config = config.validate()
        c, widths = config, (config.stem_channels, *config.channels)  # widths[l]: C_l, l = 0 .. L
        self.state_stem = nn.Conv3d(STATE_CHANNELS, c.stem_channels, kernel_size=3, padding=1)
        self.motion_stem = nn.Sequential(nn.Conv3d(2 * c.motion.num_poses, c.stem_channels, kernel_size=1), nn.ReLU())
        self.state_down = nn.ModuleList(_down(widths[i], widths[i + 1]) for i in range(c.levels))
        self.motion_down = nn.ModuleList(_down(widths[i], widths[i + 1]) for i in range(c.levels))
        fused = range(c.first_fused_level, c.levels)  # indices i of levels l = i + 1
        self.fuse = nn.ModuleDict(
            {str(i): VoxelCrossAttention(widths[i + 1], c.fusion_heads, c.fusion_window) for i in fused}
        )
        self.fuse_out = nn.ModuleDict({str(i): nn.Conv3d(widths[i + 1], widths[i + 1], 1) for i in fused})
        deepest = widths[-1]
        self.bottleneck = nn.Sequential(_join(2 * deepest, deepest), ResBlock(deepest, max(deepest // 2, 1)))
        self.up = nn.ModuleList(
            UpBlock(widths[i + 1], widths[i], max(widths[i] // 2, 1)) for i in reversed(range(c.levels))
        )
        self.joins = nn.ModuleList(_join(3 * widths[i], widths[i]) for i in reversed(range(c.levels)))
        self.head = nn.Conv3d(c.stem_channels, STATE_CHANNELS, kernel_size=1)

    def network(self, x: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
        """x [B, 4, *V0], motion [B, 2K, *V0] -> the raw output [B, 4, *V0] (module docstring)."""
        states, motions = [self.state_stem(x)], [self.motion_stem(motion)]  # level l: [B, C_l, *V_l]
        for i in range(self.config.levels):
            s = self.state_down[i](states[-1])
            m = self.motion_down[i](motions[-1])
            if str(i) in self.fuse:
                s = s + self.fuse_out[str(i)](self.fuse[str(i)](s, m))
            states.append(s)
            motions.append(m)
        u = self.bottleneck(torch.cat([states[-1], motions[-1]], dim=1))
        for k, (up, join) in enumerate(zip(self.up, self.joins)):
            level = self.config.levels - 1 - k  # the level u is brought to
            u = join(torch.cat([up(u), states[level], motions[level]], dim=1))
        return self.head(torch.relu(u))

    def forward(
        self,
        x: HairState | torch.Tensor,
        motion_map: torch.Tensor,
        target: HairState | torch.Tensor | None = None,
        loss: LossConfig = LossConfig(),
    ) -> tuple[StateOutput, dict[str, torch.Tensor]]:
        """Predicted next states [B] of states x and motion maps [B, X, Y, Z, K, 2], and the composite loss
        against `target` (without one: no losses)."""
        x = volume_inputs(x, self.config.grid, type(self).__name__, self.device)
        motion = self.motion_map_inputs(motion_map)
        if motion.shape[0] != x.shape[0]:
            raise ConfigError(f"{type(self).__name__}: {x.shape[0]} states but {motion.shape[0]} motion maps")
        out = output_from_channels(self.network(x, motion))
        if target is None:
            return out, {}
        target = volume_inputs(target, self.config.grid, type(self).__name__, self.device)
        occ, ori = targets_from_inputs(target)
        return out, hair_losses(out.occupancy_logits, out.orientation, occ, ori, [], loss)
