"""Dynamics as action-conditioned editing of the pre-trained state latents (paper: "Dynamics: Action-conditioned
State Editing"): the base class of the ControlNet model and the V-FiLM baseline.

A subclass owns a frozen `HairAutoencoder` and a trainable motion path; it implements `edit(x, motion)`, the
edited latents (h_bottom', h_top'). The base quantizes them with the frozen codebooks, decodes them with the
frozen decoder and scores the result; with `ControlNetConfig.output = "residual"` the prediction is the current
state plus the change the edit makes to the autoencoder's reconstruction (`hairbot.dynamics.residual`). The
motion map [B, X, Y, Z, K, 2] enters as [B, 2K, X, Y, Z], channel 2k + j = map[..., k, j] (j = 0 distance /
contact radius, j = 1 validity).
"""

from __future__ import annotations

import abc

import torch

from hairbot.dynamics.autoencoder import HairAutoencoder, Latents, QuantizedLatents, StateOutput, targets_from_inputs
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.losses import LossConfig, hair_losses
from hairbot.dynamics.network import VolumetricNetwork, motion_inputs
from hairbot.dynamics.residual import residual_output
from hairbot.errors import ConfigError
from hairbot.state.grid import HairState

__all__ = ["LatentEditor", "motion_inputs"]


class LatentEditor(VolumetricNetwork):
    """A frozen-able autoencoder plus a motion path that edits its latents."""

    def __init__(self, config: DynamicsModelConfig, autoencoder: HairAutoencoder | None = None):
        super().__init__()
        self.config = config.validate()
        if autoencoder is None:
            autoencoder = HairAutoencoder(config.autoencoder)
        elif autoencoder.config != config.autoencoder:
            raise ConfigError("LatentEditor: the autoencoder's config differs from config.autoencoder")
        self.autoencoder = autoencoder
        self.frozen = False
        """True after `freeze_pretrained`: the autoencoder stays in eval mode and its codebooks never move."""

    @abc.abstractmethod
    def edit(self, x: torch.Tensor, motion: torch.Tensor) -> Latents:
        """Edited latents for states x [B, 4, *V0] and motions [B, 2K, *V0]."""

    def freeze_pretrained(self) -> LatentEditor:
        """Every autoencoder tensor requires_grad=False, its codebooks non-updating, it kept in eval mode."""
        self.autoencoder.freeze()
        self.frozen = True
        return self

    def train(self, mode: bool = True) -> LatentEditor:
        super().train(mode)
        if self.frozen:
            self.autoencoder.eval()
        return self

    @property
    def display_name(self) -> str:
        """ "dymo" (ControlNet), "v-film"; "v-1layer" for the single-level ablation (ControlNet on one level)."""
        if not self.config.autoencoder.hierarchical and self.config.controlnet.conditioning == "controlnet":
            return "v-1layer"
        return {"controlnet": "dymo", "film": "v-film"}[self.config.controlnet.conditioning]

    def reconstruction(self, x: torch.Tensor) -> StateOutput:
        """The autoencoder's decoding of its own latents of x [B, 4, *V0]. In eval mode a batch of one repeated
        state (a planner's samples from one current state) is encoded once."""
        ae = self.autoencoder
        return self._once_per_state(lambda y: ae.decode(ae.quantize(ae.encode(y))), x)

    def frozen_bottom(self, x: torch.Tensor) -> torch.Tensor:
        """The frozen bottom encoder's features of x [B, 4, *V0] -> [B, D1, *V1]; in eval mode a batch of one
        repeated state is encoded once."""
        return self._once_per_state(self.autoencoder.encoder_bottom, x)

    def _once_per_state(self, fn, x: torch.Tensor):
        """fn(x) of the frozen autoencoder (a tensor or a `StateOutput`); with the autoencoder in eval mode and
        every state of x the same, fn runs on the first alone and its output is expanded to the batch (views)."""
        if self.autoencoder.training or x.shape[0] < 2 or not bool((x == x[:1]).all()):
            return fn(x)
        one, b = fn(x[:1]), x.shape[0]
        grow = lambda t: t.expand(b, *t.shape[1:])  # noqa: E731
        if isinstance(one, StateOutput):
            return StateOutput(occupancy_logits=grow(one.occupancy_logits), orientation=grow(one.orientation))
        return grow(one)

    def forward(
        self,
        x: HairState | torch.Tensor,
        motion_map: torch.Tensor,
        target: HairState | torch.Tensor | None = None,
        loss: LossConfig = LossConfig(),
    ) -> tuple[StateOutput, dict[str, torch.Tensor]]:
        """Predicted next states [B] of states x and motion maps [B, X, Y, Z, K, 2], and the composite loss
        against `target` (without one, only the commitment loss)."""
        x = self.autoencoder.inputs(x)
        motion = self.motion_map_inputs(motion_map)
        if motion.shape[0] != x.shape[0]:
            raise ConfigError(f"{type(self).__name__}: {x.shape[0]} states but {motion.shape[0]} motion maps")
        quantized: QuantizedLatents = self.autoencoder.quantize(self.edit(x, motion))
        out = self.autoencoder.decode(quantized)
        if self.config.controlnet.output == "residual":
            with torch.no_grad():
                base = self.reconstruction(x)
            out = residual_output(x, base, out)
        if target is None:
            commit = torch.stack(quantized.commitments).sum()
            return out, {"commitment": commit}
        occ, ori = targets_from_inputs(self.autoencoder.inputs(target))
        return out, hair_losses(out.occupancy_logits, out.orientation, occ, ori, quantized.commitments, loss)
