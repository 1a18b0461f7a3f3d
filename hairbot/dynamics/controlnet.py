"""The paper's dynamics model: a ControlNet-style motion path editing the frozen autoencoder's latents (paper:
"Dynamics: Action-conditioned State Editing", the figure's right half; appendix "Method Implementation").

    m0 = M0(motion)                          # [B, C_m, V0]  first motion encoder, resolution kept: a 1^3
                                             #   convolution over the 2K channels, then 3^3 residual blocks
    c_bottom = E'_bottom([x, m0])            # [B, D1, V1]   copy of E_bottom
    h_bottom = E_bottom(x)                   # [B, D1, V1]   frozen
    h_bottom' = h_bottom + Z_b(F_b(h_bottom, c_bottom))      # zero conv Z, attention fusion F (`fusion.py`)
    c_top = E'_top(c_bottom)                 # [B, D2, V2]   copy of E_top
    h_top = E_top(h_bottom')                 # [B, D2, V2]   frozen
    h_top' = h_top + Z_t(F_t(h_top, c_top))
    -> frozen codebooks -> frozen decoder (`LatentEditor`)

Weight copying, and the input width the paper leaves open: E'_bottom is E_bottom with its first convolution
widened from 4 input channels to 4 + C_m. The copy reads the state x on the first 4 channels (the pre-trained
weights, copied) and the motion features m0 on the other C_m (weights zero), as ControlNet's trainable copy
reads the frozen model's input plus the condition. So at initialisation c_bottom = h_bottom and c_top = h_top
exactly, the copies start from features the fusion knows, and the zero convolutions make the whole model's
output equal the autoencoder's reconstruction; gradients reach the zero-initialised weights at once (their
inputs are not zero) and the motion encoder one step later. E'_top reads c_bottom, the same width as E_top's
input: a plain copy. Build the model with the pre-trained autoencoder (or call `copy_pretrained()` after
loading one) so the copies start from its weights.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from hairbot.dynamics.autoencoder import STATE_CHANNELS, HairAutoencoder, Latents
from hairbot.dynamics.blocks import Encoder, ResBlock, zero_conv
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.editing import LatentEditor
from hairbot.dynamics.fusion import VoxelCrossAttention


def widened_copy(encoder: Encoder, extra_inputs: int) -> Encoder:
    """A trainable copy of `encoder` whose first convolution takes `extra_inputs` more input channels, with
    zero weights on them (the original channels keep the copied weights)."""
    twin = copy.deepcopy(encoder)
    for p in twin.parameters():
        p.requires_grad_(True)
    if extra_inputs:
        old = twin.first
        conv = nn.Conv3d(
            old.in_channels + extra_inputs,
            old.out_channels,
            kernel_size=old.kernel_size,
            stride=old.stride,
            padding=old.padding,
        )
        with torch.no_grad():
            conv.weight.zero_()
            conv.weight[:, : old.in_channels] = old.weight
            conv.bias.copy_(old.bias)
        twin.layers[0] = conv
    return twin


class ControlNetDynamics(LatentEditor):
    """Autoencoder (frozen in phase 2) + trainable motion path (module docstring)."""

    def __init__(self, config: DynamicsModelConfig, autoencoder: HairAutoencoder | None = None):
        super().__init__(config, autoencoder)
        ae, cn = config.autoencoder, config.controlnet
        cm = cn.motion_channels
        self.motion_encoder = nn.Sequential(
            nn.Conv3d(2 * cn.motion.num_poses, cm, kernel_size=1),  # mixes the K poses of a voxel
            *[ResBlock(cm, cm) for _ in range(cn.motion_blocks)],  # 3^3 neighbourhoods
            nn.ReLU(),
        )
        self.fuse_bottom = VoxelCrossAttention(ae.bottom_channels, cn.fusion_heads, cn.fusion_window)
        self.zero_bottom = zero_conv(ae.bottom_channels, ae.bottom_channels)
        if ae.hierarchical:
            self.fuse_top = VoxelCrossAttention(ae.top_channels, cn.fusion_heads, cn.fusion_window)
            self.zero_top = zero_conv(ae.top_channels, ae.top_channels)
        self.copy_pretrained()

    def copy_pretrained(self) -> ControlNetDynamics:
        """(Re)initialise the motion path's encoder copies from the autoencoder's encoders."""
        self.control_bottom = widened_copy(self.autoencoder.encoder_bottom, self.config.controlnet.motion_channels)
        if self.config.autoencoder.hierarchical:
            self.control_top = widened_copy(self.autoencoder.encoder_top, 0)
        device = next(self.autoencoder.parameters()).device
        return self.to(device)

    def edit(self, x: torch.Tensor, motion: torch.Tensor) -> Latents:
        """x [B, 4, *V0], motion [B, 2K, *V0] -> edited (h_bottom' [B, D1, *V1], h_top' [B, D2, *V2])."""
        if x.shape[1] != STATE_CHANNELS:
            raise ValueError(f"ControlNetDynamics.edit: expected x [B, 4, ...], got {tuple(x.shape)}")
        ae = self.autoencoder
        m0 = self.motion_encoder(motion)  # [B, C_m, *V0]
        c_bottom = self.control_bottom(torch.cat([x, m0], dim=1))  # [B, D1, *V1]
        h_bottom = self.frozen_bottom(x)
        h_bottom = h_bottom + self.zero_bottom(self.fuse_bottom(h_bottom, c_bottom))
        if not self.config.autoencoder.hierarchical:
            return Latents(bottom=h_bottom, top=None)
        c_top = self.control_top(c_bottom)  # [B, D2, *V2]
        h_top = ae.encoder_top(h_bottom)
        h_top = h_top + self.zero_top(self.fuse_top(h_top, c_top))
        return Latents(bottom=h_bottom, top=h_top)
