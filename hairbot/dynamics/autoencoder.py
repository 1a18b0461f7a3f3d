"""The 3D VQ-VAE-2 state autoencoder (paper: "State Latent Space Pre-training"; appendix "Method
Implementation").

    x = [occ, ori]                         # [B, 4, V0]   occupancy 0/1, sign-canonical unit orientation
    h_bottom = E_bottom(x)                 # [B, D1, V1]
    h_top = E_top(h_bottom)                # [B, D2, V2]
    q_top = VQ_top(P_top(h_top))           # [B, d, V2]
    prior = D_top(q_top)                   # [B, d, V1]   the top level decoded to V1
    q_bottom = VQ_bottom(P_bottom([h_bottom, prior]))   # [B, d, V1]  concatenated, projected, quantized
    y = D([q_bottom, U_top(q_top)])        # [B, 4, V0]   U_top: transposed-conv up-sampling of q_top to V1

Output: occupancy logits y[:, 0] [B, X, Y, Z]; orientation y[:, 1:4] normalised to unit length and
sign-canonicalised (`hairbot.state.canonical_sign`) [B, X, Y, Z, 3]. With `hierarchical=False` (the single-level
VQ ablation) there is no top level: q_bottom = VQ_bottom(P_bottom(h_bottom)) and y = D(q_bottom).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from hairbot.dynamics.blocks import Decoder, Encoder, UpBlock
from hairbot.dynamics.config import AutoencoderConfig
from hairbot.dynamics.losses import LossConfig, hair_losses
from hairbot.dynamics.quantize import ProjectedQuantizer, Quantized
from hairbot.errors import ConfigError
from hairbot.state.grid import GridConfig, HairState, canonical_sign

STATE_CHANNELS = 4
"""Input channels of a state: occupancy, then the orientation's x, y, z."""


@dataclass(frozen=True, eq=False)
class Latents:
    """Encoder outputs before quantization."""

    bottom: torch.Tensor
    """[B, D1, *V1] h_bottom."""
    top: torch.Tensor | None
    """[B, D2, *V2] h_top (None for the single-level ablation)."""


@dataclass(frozen=True, eq=False)
class QuantizedLatents:
    """Both levels after quantization."""

    bottom: Quantized
    """q_bottom [B, d, *V1] and its codes."""
    top: Quantized | None
    """q_top [B, d, *V2] and its codes (None for the single-level ablation)."""

    @property
    def commitments(self) -> list[torch.Tensor]:
        """The commitment loss of each level, [] each."""
        return [q.commitment for q in (self.bottom, self.top) if q is not None]


@dataclass(frozen=True, eq=False)
class StateOutput:
    """A decoded state, before thresholding."""

    occupancy_logits: torch.Tensor
    """[B, X, Y, Z] logits of occupancy."""
    orientation: torch.Tensor
    """[B, X, Y, Z, 3] unit, sign-canonical orientation (every voxel, occupied or not)."""


def state_inputs(states: HairState) -> torch.Tensor:
    """The network input of a batch of states: [B, 4, X, Y, Z] float32 (occupancy 0/1, orientation)."""
    occ = torch.as_tensor(states.occupancy)
    ori = torch.as_tensor(states.orientation)
    if occ.dim() != 4:
        raise ConfigError(f"state_inputs: expected a batch [B] of states, got batch shape {states.batch_shape}")
    return torch.cat([occ[:, None].float(), ori.movedim(-1, 1).float()], dim=1)


def volume_inputs(x: HairState | torch.Tensor, grid: GridConfig, where: str, device: torch.device) -> torch.Tensor:
    """States (or a network input) as the network input [B, 4, X, Y, Z] float32 on `device`; ConfigError naming
    `where` unless they are on `grid`."""
    if isinstance(x, HairState):
        if x.grid != grid:
            raise ConfigError(
                f"{where}: the states' grid {x.grid.shape} at {x.grid.voxel_m} m differs from the "
                f"model's {grid.shape} at {grid.voxel_m} m"
            )
        x = state_inputs(x)
    expected = (STATE_CHANNELS, *grid.shape)
    if x.dim() != 5 or tuple(x.shape[1:]) != expected:
        shape = ", ".join(map(str, expected))
        raise ConfigError(f"{where}: expected input [B, {shape}], got {tuple(x.shape)}")
    return x.to(device, torch.float32)


def output_from_channels(y: torch.Tensor) -> StateOutput:
    """A decoder's output [B, 4, X, Y, Z] -> occupancy logits (channel 0) and the unit, sign-canonical
    orientation of channels 1-3."""
    ori = y[:, 1:4].movedim(1, -1)  # [B, X, Y, Z, 3]
    ori = canonical_sign(ori / ori.norm(dim=-1, keepdim=True).clamp_min(1e-6))
    return StateOutput(occupancy_logits=y[:, 0], orientation=ori)


def state_from_output(out: StateOutput, grid: GridConfig, threshold: float = 0.5) -> HairState:
    """A `HairState` on `grid`: occupied where sigmoid(logit) > threshold, the predicted orientation there."""
    occ = torch.sigmoid(out.occupancy_logits.detach()) > threshold
    ori = torch.where(occ[..., None], out.orientation.detach().float(), 0.0)
    return HairState(occupancy=occ, orientation=ori.contiguous(), grid=grid)


def targets_from_inputs(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(occupancy [B, X, Y, Z] bool, orientation [B, X, Y, Z, 3]) of a network input x [B, 4, X, Y, Z]."""
    return x[:, 0] > 0.5, x[:, 1:4].movedim(1, -1)


class HairAutoencoder(nn.Module):
    """Hierarchical (two-level) VQ autoencoder of volumetric hair states (module docstring)."""

    def __init__(self, config: AutoencoderConfig):
        super().__init__()
        self.config = config.validate()
        c, d = config, config.embed_dim
        res_b, res_t = c.residual_channels, 2 * c.residual_channels
        self.encoder_bottom = Encoder(STATE_CHANNELS, c.bottom_channels, c.bottom_factor, c.residual_blocks, res_b)
        if c.hierarchical:
            self.encoder_top = Encoder(c.bottom_channels, c.top_channels, c.top_factor, c.residual_blocks, res_t)
            self.quantize_top = ProjectedQuantizer(c.top_channels, d, c.top_codes)
            self.decoder_top = Decoder(d, d, c.top_channels, c.top_factor, c.residual_blocks, res_t)
            self.upsample_top = nn.Sequential(*[UpBlock(d, d, d) for _ in range(c.top_factor.bit_length() - 1)])
            self.quantize_bottom = ProjectedQuantizer(c.bottom_channels + d, d, c.bottom_codes)
            decoder_in = 2 * d
        else:
            self.quantize_bottom = ProjectedQuantizer(c.bottom_channels, d, c.bottom_codes)
            decoder_in = d
        self.decoder = Decoder(decoder_in, STATE_CHANNELS, c.bottom_channels, c.bottom_factor, c.residual_blocks, res_b)

    @property
    def quantizers(self) -> list[nn.Module]:
        """The `VectorQuantizer` of each level."""
        levels = [self.quantize_bottom] + ([self.quantize_top] if self.config.hierarchical else [])
        return [q.quantizer for q in levels]

    def inputs(self, x: HairState | torch.Tensor) -> torch.Tensor:
        """x as the network input [B, 4, X, Y, Z] on the model's device, checking the grid."""
        return volume_inputs(x, self.config.grid, "HairAutoencoder", next(self.parameters()).device)

    def encode(self, x: HairState | torch.Tensor) -> Latents:
        """States -> (h_bottom [B, D1, *V1], h_top [B, D2, *V2] or None)."""
        h_bottom = self.encoder_bottom(self.inputs(x))
        return Latents(bottom=h_bottom, top=self.encoder_top(h_bottom) if self.config.hierarchical else None)

    def quantize(self, latents: Latents) -> QuantizedLatents:
        """Top level first; its decoding to V1 conditions the bottom quantization."""
        if latents.top is None:
            return QuantizedLatents(bottom=self.quantize_bottom(latents.bottom), top=None)
        top = self.quantize_top(latents.top)
        prior = self.decoder_top(top.quantized)  # [B, d, *V1]
        bottom = self.quantize_bottom(torch.cat([latents.bottom, prior], dim=1))
        return QuantizedLatents(bottom=bottom, top=top)

    def decode(self, quantized: QuantizedLatents) -> StateOutput:
        """Quantized latents -> occupancy logits and unit orientation on V0."""
        z = quantized.bottom.quantized
        if quantized.top is not None:
            z = torch.cat([z, self.upsample_top(quantized.top.quantized)], dim=1)  # [B, 2d, *V1]
        return output_from_channels(self.decoder(z))  # [B, 4, *V0] -> occupancy logits, orientation

    def forward(
        self, x: HairState | torch.Tensor, loss: LossConfig = LossConfig()
    ) -> tuple[StateOutput, dict[str, torch.Tensor]]:
        """Reconstruction of x and the composite loss against x (`hair_losses`: focal, dice, orientation,
        commitment, total)."""
        x = self.inputs(x)
        quantized = self.quantize(self.encode(x))
        out = self.decode(quantized)
        occ, ori = targets_from_inputs(x)
        return out, hair_losses(out.occupancy_logits, out.orientation, occ, ori, quantized.commitments, loss)

    def to_state(self, out: StateOutput, threshold: float = 0.5) -> HairState:
        """A `HairState` on the model's grid: occupied where sigmoid(logit) > threshold, orientation there."""
        return state_from_output(out, self.config.grid, threshold)

    def freeze(self) -> HairAutoencoder:
        """Every parameter requires_grad=False, every codebook non-updating, eval mode."""
        for p in self.parameters():
            p.requires_grad_(False)
        for q in self.quantizers:
            q.freeze()
        return self.eval()
