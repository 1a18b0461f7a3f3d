"""The planning cost: strand-level distance of predicted states to the goal, plus optional stroke penalties.

Paper, "Closed-loop Goal-conditioned Hair Styling" > Implementation Details: "the MPPI planning cost is defined
as the strand-level distance between strand segments reconstructed from the predicted future states and the
goal state". Segments are traced through each state's orientation field (`hairbot.state.trace_segments`, on
the cost's device; the goal's once, at construction) and compared with CD_strand (`cd_strand_batched`), m.

Optional penalties, off by default (ours): `length_weight` x the stroke's arc length (m), and
`keepout_weight` x how far the comb's tip path comes inside `keepout_margin_m` of the eye keep-out spheres and
the face (as a fraction of the margin, 0..1). The robot layer enforces the keep-out zones anyway; the penalty
only steers samples away from their edge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.spatial import cKDTree

from hairbot.errors import ConfigError, require
from hairbot.head import EYE_CENTERS, EYE_RADIUS, HeadModel, HeadRegion, default_head
from hairbot.metrics import CANDIDATES, cd_strand_batched
from hairbot.state.grid import HairState
from hairbot.state.segments import SegmentConfig, trace_segments
from hairbot.stroke import Stroke


@dataclass(kw_only=True, frozen=True)
class CostConfig:
    """How predicted states and strokes are scored."""

    segments: SegmentConfig = field(default_factory=SegmentConfig)
    """How strand segments are traced through the states' orientation fields."""
    candidates: int = CANDIDATES
    """Target segments CD_strand measures per source segment before its exact bound check (speed only)."""
    length_weight: float = 0.0
    """Cost per metre of stroke arc length, m/m (0: off)."""
    keepout_weight: float = 0.0
    """Cost of a tip path touching a keep-out zone, m, scaled by the fraction of the margin it is inside (0: off)."""
    keepout_margin_m: float = 0.03
    """Distance from the eye keep-out spheres and the face at which the keep-out penalty starts, m."""
    eye_margin_m: float = 0.03
    """Eye keep-out sphere radius beyond `hairbot.head.EYE_RADIUS`, m (the safety layer's default)."""

    def validate(self) -> "CostConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(isinstance(self.segments, SegmentConfig), "segments", "a SegmentConfig")
        need(self.candidates >= 1, "candidates", ">= 1")
        need(math.isfinite(self.length_weight) and self.length_weight >= 0, "length_weight", "a finite value >= 0")
        need(math.isfinite(self.keepout_weight) and self.keepout_weight >= 0, "keepout_weight", "a finite value >= 0")
        need(math.isfinite(self.keepout_margin_m) and self.keepout_margin_m > 0, "keepout_margin_m", "> 0 m")
        need(math.isfinite(self.eye_margin_m) and self.eye_margin_m >= 0, "eye_margin_m", ">= 0 m")
        return self


def has_hair(state: HairState) -> torch.Tensor | np.ndarray:
    """[*B] bool: the state has at least one occupied voxel."""
    occ = state.occupancy
    return occ.reshape(*occ.shape[:-3], -1).any(-1)


class StrandCost:
    """CD_strand of predicted states to one goal state (traced once). goal: an unbatched `HairState` with hair."""

    def __init__(
        self,
        goal: HairState,
        config: CostConfig | None = None,
        *,
        device: str | torch.device = "cpu",
        head: HeadModel | None = None,
    ):
        self.config = (config or CostConfig()).validate()
        if not isinstance(goal, HairState):
            raise ConfigError(f"StrandCost: expected the goal as a HairState, got {type(goal).__name__}")
        if goal.batch_shape:
            raise ConfigError(f"StrandCost: expected one goal state, got a batch {goal.batch_shape}")
        if not bool(has_hair(goal)):
            raise ConfigError("StrandCost: the goal state has no hair (no occupied voxel)")
        self.device = torch.device(device)
        self.grid = goal.grid
        self.goal_segments = trace_segments(goal, self.config.segments, self.device)  # [M, L, 3]
        self.uses_strokes = self.config.length_weight > 0 or self.config.keepout_weight > 0
        self._keepout = _KeepOut(head or default_head(), self.config.eye_margin_m) if self.uses_strokes else None

    def __call__(self, states: HairState) -> torch.Tensor:
        """CD_strand of states [B] to the goal -> [B] float64 m (inf for a state with no hair)."""
        if states.grid != self.grid:
            raise ConfigError(
                f"StrandCost: the states' grid {states.grid.shape} at {states.grid.voxel_m} m differs from the "
                f"goal's {self.grid.shape} at {self.grid.voxel_m} m"
            )
        states = states.to_torch(self.device)
        segments = trace_segments(states, self.config.segments, self.device)
        cost = cd_strand_batched(segments, self.goal_segments, candidates=self.config.candidates).to(torch.float64)
        return torch.where(torch.isfinite(cost) & has_hair(states), cost, math.inf)

    def stroke_penalty(self, strokes: Sequence[Stroke]) -> torch.Tensor:
        """[len(strokes)] float64 m: the length and keep-out penalties (0 when both weights are 0)."""
        cfg = self.config
        out = torch.zeros(len(strokes), dtype=torch.float64)
        if not self.uses_strokes:
            return out
        for i, s in enumerate(strokes):
            comb = s.tips[1:-1]  # the poses on the scalp (put-down and lift-off excluded)
            length = float(np.linalg.norm(np.diff(comb, axis=0), axis=1).sum())
            inside = max(0.0, 1.0 - self._keepout.distance(s.tips).min() / cfg.keepout_margin_m)
            out[i] = cfg.length_weight * length + cfg.keepout_weight * inside
        return out


class _KeepOut:
    """Distance from points to the keep-out zones: the eye spheres and the face's surface (FACE, EYE vertices)."""

    def __init__(self, head: HeadModel, eye_margin_m: float):
        face = np.isin(head.vertex_regions, (HeadRegion.FACE, HeadRegion.EYE))
        self._face = cKDTree(head.vertices[face].astype(np.float64))
        self._eye_radius = EYE_RADIUS + eye_margin_m

    def distance(self, points: np.ndarray) -> np.ndarray:
        """points [P, 3] m, head frame -> [P] m (0 inside a zone)."""
        eye = np.linalg.norm(points[:, None] - EYE_CENTERS[None], axis=-1).min(-1) - self._eye_radius
        face, _ = self._face.query(points)
        return np.maximum(np.minimum(eye, face), 0.0)
