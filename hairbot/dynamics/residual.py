"""Residual decoding of an edited state: the prediction is the current state plus the change the edit makes to
the frozen autoencoder's own reconstruction, so the autoencoder's reconstruction error cancels and a motion path
that edits nothing predicts exactly the current state (the identity model).

    base = D(Q(E(x)))                     # the reconstruction of the current state x [B, 4, V0]
    edit = D(Q(E'(x, motion)))            # the edited prediction (`LatentEditor.edit`)
    p    = clamp(occ(x) + sigmoid(edit.logits) - sigmoid(base.logits), eps, 1 - eps)
    ori  = canon(normalize(ori(x) + edit.ori - base.ori))  where x is occupied, else edit.ori

The orientations are lines (sign-free): `edit.ori` and `ori(x)` are first turned to the side of `base.ori`, so a
change of sign convention between them is not read as a half-turn.
"""

from __future__ import annotations

import torch

from hairbot.dynamics.autoencoder import StateOutput, targets_from_inputs
from hairbot.state.grid import canonical_sign

__all__ = ["residual_output", "PROBABILITY_EPS"]

PROBABILITY_EPS = 1e-4
"""Occupancy probabilities are clamped to [eps, 1 - eps] before the logit (finite losses, logits within +-9.2)."""


def _aligned(v: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """v [..., 3] turned to the half-space of `reference` [..., 3] (lines: v and -v are the same)."""
    sign = torch.where((v * reference).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    return v * sign


def residual_output(x: torch.Tensor, base: StateOutput, edit: StateOutput) -> StateOutput:
    """The residual prediction (module docstring) for the network input x [B, 4, X, Y, Z] of the current states,
    the reconstruction `base` and the edited decoding `edit` (both [B, X, Y, Z] logits, [B, X, Y, Z, 3] unit).
    The orientation change is computed on the occupied voxels alone (elsewhere the edit's orientation stands)."""
    occupied, orientation = targets_from_inputs(x)
    p = occupied.float() + torch.sigmoid(edit.occupancy_logits) - torch.sigmoid(base.occupancy_logits)
    p = p.clamp(PROBABILITY_EPS, 1.0 - PROBABILITY_EPS)
    logits = torch.log(p) - torch.log1p(-p)
    where = occupied.nonzero(as_tuple=True)
    reference = base.orientation[where]  # [P, 3], P occupied voxels
    change = _aligned(edit.orientation[where], reference) - reference
    moved = _aligned(orientation[where], reference) + change
    moved = moved / moved.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    ori = edit.orientation.index_put(where, canonical_sign(moved).to(edit.orientation.dtype))
    return StateOutput(occupancy_logits=logits, orientation=ori)
