"""The networks behind `LearnedDynamics` (`hairbot.dynamics.learned`): what every learned dynamics model is to
the predict path, the weight files and training.

- `DynamicsNetwork`: an `nn.Module` with a `config` (one of `hairbot.dynamics.presets.ARCHITECTURES`'), a
  `display_name` for tables, `freeze_pretrained()` (a no-op for models without a pre-trained part) and
  `predict_next(states, tips, axes, threshold) -> HairState`, the batched no-grad step `LearnedDynamics` calls.
- `VolumetricNetwork`: the models that read a state and a motion map and decode an occupancy and orientation
  volume (ControlNet, V-FiLM, V-1layer, V-UNet): `forward(x, motion_map, target, loss) -> (StateOutput,
  losses)`; `predict_next` builds the motion map of the key poses on the model's device
  (`motion_map_from_poses`), runs `forward` and thresholds the occupancy.
"""

from __future__ import annotations

import abc

import torch
from torch import nn

from hairbot.dynamics.autoencoder import StateOutput, state_from_output
from hairbot.errors import ConfigError
from hairbot.state.grid import HairState
from hairbot.state.motion import motion_map_from_poses


def motion_inputs(motion_map: torch.Tensor) -> torch.Tensor:
    """[B, X, Y, Z, K, 2] -> [B, 2K, X, Y, Z] float32 (channel 2k + j = map[..., k, j]). Under no_grad a
    view of a contiguous map in the channels-last layout (no copy); with autograd on, contiguous (oneDNN's
    CPU backward of a 3D convolution crashes on the channels-last view)."""
    if motion_map.dim() != 6 or motion_map.shape[-1] != 2:
        raise ConfigError(f"motion map: expected [B, X, Y, Z, K, 2], got {tuple(motion_map.shape)}")
    b, x, y, z, k, _ = motion_map.shape
    m = motion_map.float().reshape(b, x, y, z, 2 * k).permute(0, 4, 1, 2, 3)
    return m.contiguous() if torch.is_grad_enabled() else m


class DynamicsNetwork(nn.Module, abc.ABC):
    """A learned dynamics model's network (module docstring)."""

    config: object
    """Its validated config (`grid` and `motion` say what it reads)."""

    @property
    @abc.abstractmethod
    def display_name(self) -> str:
        """Short model name for tables ("dymo", "v-film", "v-1layer", "v-unet", "pc-gnn")."""

    def freeze_pretrained(self) -> DynamicsNetwork:
        """Freeze the pre-trained part, if any (models trained from scratch have none)."""
        return self

    def trainable_parameters(self) -> list[nn.Parameter]:
        """Parameters that require a gradient."""
        return [p for p in self.parameters() if p.requires_grad]

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    @abc.abstractmethod
    def predict_next(
        self, states: HairState, tips: torch.Tensor, axes: torch.Tensor, threshold: float = 0.5
    ) -> HairState:
        """Next states [B] on the model's grid of checked states [B] and key poses tips, axes [B, K, 3] m (head
        frame), on the model's device; the caller holds `torch.no_grad()` and eval mode."""


class VolumetricNetwork(DynamicsNetwork):
    """A network from (state volume, motion map) to a decoded state volume (module docstring)."""

    @abc.abstractmethod
    def forward(
        self, x: HairState | torch.Tensor, motion_map: torch.Tensor, target=None, loss=None
    ) -> tuple[StateOutput, dict[str, torch.Tensor]]:
        """Predicted next states of states x and motion maps [B, X, Y, Z, K, 2], and the losses against target."""

    def motion_map_inputs(self, motion_map: torch.Tensor) -> torch.Tensor:
        """The motion map as the network input [B, 2K, *V0] on the model's device, checking its shape."""
        m = motion_inputs(motion_map)
        expected = (2 * self.config.motion.num_poses, *self.config.grid.shape)
        if tuple(m.shape[1:]) != expected:
            raise ConfigError(
                f"{type(self).__name__}: expected a motion map [B, {', '.join(map(str, self.config.grid.shape))}, "
                f"{self.config.motion.num_poses}, 2], got {tuple(motion_map.shape)}"
            )
        return m.to(next(self.parameters()).device)

    def predict_next(
        self, states: HairState, tips: torch.Tensor, axes: torch.Tensor, threshold: float = 0.5
    ) -> HairState:
        motion = motion_map_from_poses(tips, axes, self.config.grid, self.config.motion)
        out, _ = self(states, motion)
        return state_from_output(out, self.config.grid, threshold)
