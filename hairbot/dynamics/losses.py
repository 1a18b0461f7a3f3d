"""The composite loss of both training phases (paper: "Supervision").

- occupancy: focal loss (Lin et al. 2017) + soft Dice loss on the occupancy logits (hair is a thin shell:
  most voxels are empty);
- orientation: L1 between predicted and true unit orientations over the truly occupied voxels, symmetric in
  sign: min(|v - t|_1, |v + t|_1) per voxel (v and -v are the same strand direction);
- codebook matching: the EMA commitment loss mean ||z - sg(e)||^2 of each quantizer (`hairbot.dynamics.quantize`).

total = focal * L_focal + dice * L_dice + orientation * L_ori + commitment * sum of the commitment losses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from hairbot.errors import require


@dataclass(kw_only=True, frozen=True)
class LossConfig:
    """Weights and shape parameters of the composite loss."""

    focal: float = 1.0
    """Weight of the focal loss."""
    dice: float = 1.0
    """Weight of the soft Dice loss."""
    orientation: float = 1.0
    """Weight of the symmetric orientation L1."""
    commitment: float = 0.25
    """Weight beta of the commitment losses (VQ-VAE's 0.25)."""
    focal_alpha: float = 0.25
    """Focal loss weight of the occupied class (1 - alpha for empty voxels; Lin et al.'s 0.25)."""
    focal_gamma: float = 2.0
    """Focal loss focusing exponent (Lin et al.'s 2)."""
    dice_smooth: float = 1.0
    """Additive smoothing of the soft Dice ratio (keeps empty targets finite)."""

    def validate(self) -> LossConfig:
        for name in ("focal", "dice", "orientation", "commitment"):
            value = getattr(self, name)
            require(self, math.isfinite(value) and value >= 0, name, "a finite weight >= 0")
        require(self, 0.0 <= self.focal_alpha <= 1.0, "focal_alpha", "a value in [0, 1]")
        require(self, self.focal_gamma >= 0, "focal_gamma", ">= 0")
        require(self, self.dice_smooth > 0, "dice_smooth", "> 0")
        return self


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 0.25, gamma: float = 2.0) -> torch.Tensor:
    """Mean over voxels of -alpha_t (1 - p_t)^gamma log p_t. logits [B, *V], target [B, *V] (0/1) -> []."""
    target = target.to(logits.dtype)
    log_p = F.logsigmoid(logits)
    log_not_p = F.logsigmoid(-logits)
    log_pt = target * log_p + (1 - target) * log_not_p  # log p_t
    alpha_t = target * alpha + (1 - target) * (1 - alpha)
    return (-alpha_t * (1 - log_pt.exp()).pow(gamma) * log_pt).mean()


def soft_dice_loss(logits: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Mean over the batch of 1 - (2 sum p t + s) / (sum p + sum t + s), p = sigmoid(logits). [B, *V] -> []."""
    p = torch.sigmoid(logits).flatten(1)
    t = target.to(p.dtype).flatten(1)
    ratio = (2 * (p * t).sum(1) + smooth) / (p.sum(1) + t.sum(1) + smooth)
    return (1 - ratio).mean()


def orientation_loss(pred: torch.Tensor, target: torch.Tensor, occupied: torch.Tensor) -> torch.Tensor:
    """Mean over occupied voxels of min(|v - t|_1, |v + t|_1). pred, target [B, *V, 3], occupied [B, *V] -> [];
    0 when no voxel is occupied."""
    direct = (pred - target).abs().sum(-1)
    flipped = (pred + target).abs().sum(-1)
    per_voxel = torch.minimum(direct, flipped)  # [B, *V]
    mask = occupied.to(per_voxel.dtype)
    return (per_voxel * mask).sum() / mask.sum().clamp_min(1.0)


def hair_losses(
    occupancy_logits: torch.Tensor,
    orientation: torch.Tensor,
    target_occupancy: torch.Tensor,
    target_orientation: torch.Tensor,
    commitments: Sequence[torch.Tensor],
    config: LossConfig = LossConfig(),
) -> dict[str, torch.Tensor]:
    """Every term and the weighted `total`: occupancy_logits [B, X, Y, Z], orientation [B, X, Y, Z, 3] unit,
    target_occupancy [B, X, Y, Z] bool, target_orientation [B, X, Y, Z, 3], commitments: [] each. Computed in
    float32, also under bf16 autocast."""
    occupancy_logits, orientation = occupancy_logits.float(), orientation.float()
    target_orientation = target_orientation.float()
    commitments = [c.float() for c in commitments]
    focal = focal_loss(occupancy_logits, target_occupancy, config.focal_alpha, config.focal_gamma)
    dice = soft_dice_loss(occupancy_logits, target_occupancy, config.dice_smooth)
    ori = orientation_loss(orientation, target_orientation, target_occupancy)
    commit = torch.stack(list(commitments)).sum() if commitments else occupancy_logits.new_zeros(())
    total = config.focal * focal + config.dice * dice + config.orientation * ori + config.commitment * commit
    return {"focal": focal, "dice": dice, "orientation": ori, "commitment": commit, "total": total}
