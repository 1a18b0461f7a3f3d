"""The PC-GNN baseline's supervision (paper: appendix "Method Implementation", "PC-GNN Baseline"): Chamfer distance
on positions and the bidirectional cosine distance on orientations, pairs by nearest neighbour; no EMD.

For predicted points P and true points Q of one state, with nn_Q(p) the point of Q nearest to p:

    chamfer(P, Q) = 1/2 (mean_p |p - nn_Q(p)| + mean_q |q - nn_P(q)|)                      m
    cosine(P, Q)  = 1/2 (mean_p (1 - |cos(o_p, o_nn_Q(p))|) + mean_q (1 - |cos(o_q, o_nn_P(q))|))   in [0, 1]

The absolute value makes the cosine term sign-invariant (v and -v are one strand direction). Both are means over
the batch; the nearest neighbours are chosen without gradient, the distances and cosines of the chosen pairs
carry it. total = chamfer_weight * chamfer / length_scale_m + cosine_weight * cosine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from hairbot.errors import require


@dataclass(kw_only=True, frozen=True)
class PointLossConfig:
    """Weights of the PC-GNN loss."""

    chamfer: float = 1.0
    """Weight of the Chamfer distance (in units of `length_scale_m`)."""
    cosine: float = 1.0
    """Weight of the bidirectional cosine distance."""
    length_scale_m: float = 0.01
    """The Chamfer distance enters the total divided by this (ours: 1 cm, so both terms are O(0.1 - 1))."""

    def validate(self) -> PointLossConfig:
        for name in ("chamfer", "cosine"):
            require(self, math.isfinite(getattr(self, name)) and getattr(self, name) >= 0, name, "a weight >= 0")
        require(self, self.length_scale_m > 0, "length_scale_m", "a length > 0 m")
        return self


def nearest(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Index of the point of b nearest to each point of a: a [B, P, 3], b [B, Q, 3] -> [B, P] int64 (no grad)."""
    with torch.no_grad():
        return torch.cdist(a.float(), b.float()).argmin(dim=-1)


def _gather(points: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """points [B, Q, C], index [B, P] -> [B, P, C]."""
    return points.gather(1, index[..., None].expand(*index.shape, points.shape[-1]))


def _length(v: torch.Tensor) -> torch.Tensor:
    """|v| [..., 3] -> [...], with a zero gradient (not NaN) where v = 0."""
    square = v.square().sum(-1)
    return torch.where(square > 0, square.clamp_min(1e-30).sqrt(), torch.zeros_like(square))


def chamfer_distance(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """Symmetric Chamfer distance (module docstring), m: pred [B, P, 3], truth [B, Q, 3] -> []."""
    to_truth = _length(pred - _gather(truth, nearest(pred, truth)))  # [B, P]
    to_pred = _length(truth - _gather(pred, nearest(truth, pred)))  # [B, Q]
    return 0.5 * (to_truth.mean() + to_pred.mean())


def _line_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """1 - |cos(a, b)| of directions [..., 3] -> [...] in [0, 1]."""
    cos = (a * b).sum(-1) / (_length(a) * _length(b)).clamp_min(1e-12)
    return 1.0 - cos.abs()


def bidirectional_cosine(
    pred_xyz: torch.Tensor, pred_dir: torch.Tensor, truth_xyz: torch.Tensor, truth_dir: torch.Tensor
) -> torch.Tensor:
    """Sign-invariant cosine distance of nearest-neighbour pairs, both directions (module docstring):
    [B, P, 3] x2, [B, Q, 3] x2 -> []."""
    forward = _line_distance(pred_dir, _gather(truth_dir, nearest(pred_xyz, truth_xyz)))  # [B, P]
    backward = _line_distance(truth_dir, _gather(pred_dir, nearest(truth_xyz, pred_xyz)))  # [B, Q]
    return 0.5 * (forward.mean() + backward.mean())


def point_losses(
    pred_xyz: torch.Tensor,
    pred_dir: torch.Tensor,
    truth_xyz: torch.Tensor,
    truth_dir: torch.Tensor,
    config: PointLossConfig = PointLossConfig(),
) -> dict[str, torch.Tensor]:
    """{"chamfer" (m), "cosine", "total"} of predicted points against true ones, in float32."""
    pred_xyz, pred_dir, truth_xyz, truth_dir = (t.float() for t in (pred_xyz, pred_dir, truth_xyz, truth_dir))
    chamfer = chamfer_distance(pred_xyz, truth_xyz)
    cosine = bidirectional_cosine(pred_xyz, pred_dir, truth_xyz, truth_dir)
    total = config.chamfer * chamfer / config.length_scale_m + config.cosine * cosine
    return {"chamfer": chamfer, "cosine": cosine, "total": total}
