"""The V-FiLM baseline (paper: appendix "Method Implementation", "V-FiLM Baseline"): the same frozen autoencoder,
conditioned on a 1-D motion embedding by a feature-wise affine transform (FiLM, Perez et al. 2018) of each
state encoder's output channels.

    e = pool(M(motion))                                   # [B, E]   strided 3D convs, global average pool
    (g_b, b_b) = L_b(e); h_bottom' = h_bottom (1 + g_b) + b_b        # [B, D1, V1], per channel
    h_top = E_top(h_bottom'); (g_t, b_t) = L_t(e); h_top' = h_top (1 + g_t) + b_t

L_b and L_t start at zero, so the untrained baseline reproduces the autoencoder, as the ControlNet model does.
The motion encoder's widths (C_m, 2 C_m, E over three halvings) are ours.
"""

from __future__ import annotations

import torch
from torch import nn

from hairbot.dynamics.autoencoder import HairAutoencoder, Latents
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.editing import LatentEditor


def _zero_linear(inputs: int, outputs: int) -> nn.Linear:
    layer = nn.Linear(inputs, outputs)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class FiLMDynamics(LatentEditor):
    """Autoencoder (frozen in phase 2) + a global motion embedding modulating its encoders' channels."""

    def __init__(self, config: DynamicsModelConfig, autoencoder: HairAutoencoder | None = None):
        super().__init__(config, autoencoder)
        ae, cn = config.autoencoder, config.controlnet
        cm, e = cn.motion_channels, cn.film_channels
        self.motion_encoder = nn.Sequential(
            nn.Conv3d(2 * cn.motion.num_poses, cm, kernel_size=4, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv3d(cm, 2 * cm, kernel_size=4, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv3d(2 * cm, e, kernel_size=3, padding=1),
            nn.ReLU(),
            nn.AdaptiveAvgPool3d(1),
            nn.Flatten(),
        )
        self.film_bottom = _zero_linear(e, 2 * ae.bottom_channels)
        if ae.hierarchical:
            self.film_top = _zero_linear(e, 2 * ae.top_channels)

    @staticmethod
    def _modulate(h: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        gain, shift = film[:, :, None, None, None].chunk(2, dim=1)  # [B, C, 1, 1, 1] each
        return h * (1 + gain) + shift

    def edit(self, x: torch.Tensor, motion: torch.Tensor) -> Latents:
        """x [B, 4, *V0], motion [B, 2K, *V0] -> modulated (h_bottom', h_top')."""
        ae = self.autoencoder
        e = self.motion_encoder(motion)  # [B, E]
        h_bottom = self._modulate(self.frozen_bottom(x), self.film_bottom(e))
        if not self.config.autoencoder.hierarchical:
            return Latents(bottom=h_bottom, top=None)
        h_top = self._modulate(ae.encoder_top(h_bottom), self.film_top(e))
        return Latents(bottom=h_bottom, top=h_top)
