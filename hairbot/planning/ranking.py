"""Rank agreement of the planner's sample costs between two states of the same hair (issue 27, section 3).

MPPI only uses the order of its samples' costs (the softmax weights of `mppi`), so what perception must get right
is the order: the 48 samples of one iteration, rolled out by the dynamics model from the oracle state (the
simulator's strands voxelized) and from the state estimated from camera views, scored against the same goal by
the planner's own objective (mean CD_strand over the horizon). The agreement of the two cost vectors:

    spearman   Spearman's rho of the costs (Pearson correlation of their ranks, ties averaged)
    kendall    Kendall's tau-b (pairs ordered alike less pairs ordered unlike, corrected for ties)
    top1       whether the other state's best sample is the reference's best
    regret_m   reference cost of the other state's best sample less the reference's best, m (>= 0): what
               choosing on the estimate costs, measured on the oracle

Samples that either state leaves unscored (infinite: the prefilter rejected them; the same actions on both, as
the prefilter sees only the action) are left out. Fewer than 3 scored samples, or costs all equal on one side
(the identity model predicts the input state for every sample, so its costs tie), give NaN correlations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy import stats

from hairbot.errors import ConfigError
from hairbot.planning.planner import Planner
from hairbot.state.grid import HairState


@dataclass(frozen=True)
class RankAgreement:
    """How well one cost vector orders the samples as a reference one does (module docstring)."""

    spearman: float
    kendall: float
    top1: bool
    regret_m: float
    samples: int
    """Samples scored on both sides (finite costs)."""

    def to_json(self) -> dict:
        nan = lambda x: None if isinstance(x, float) and math.isnan(x) else x  # noqa: E731
        return {
            "spearman": nan(self.spearman),
            "kendall": nan(self.kendall),
            "top1": self.top1,
            "regret_m": nan(self.regret_m),
            "samples": self.samples,
        }


def rank_agreement(reference: np.ndarray, other: np.ndarray) -> RankAgreement:
    """Agreement of costs `other` [K] with `reference` [K] over the samples finite in both (module docstring)."""
    a = np.asarray(reference, dtype=np.float64)
    b = np.asarray(other, dtype=np.float64)
    if a.ndim != 1 or a.shape != b.shape:
        raise ConfigError(f"rank_agreement: expected two cost vectors [K] of one length, got {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    n = int(keep.sum())
    if n == 0:
        return RankAgreement(spearman=math.nan, kendall=math.nan, top1=False, regret_m=math.nan, samples=0)
    regret = float(a[int(np.argmin(b))] - a.min())
    top1 = regret == 0.0
    if n < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return RankAgreement(spearman=math.nan, kendall=math.nan, top1=top1, regret_m=regret, samples=n)
    rho = float(stats.spearmanr(a, b).statistic)
    tau = float(stats.kendalltau(a, b, variant="b").statistic)
    return RankAgreement(spearman=rho, kendall=tau, top1=top1, regret_m=regret, samples=n)


def first_samples(planner: Planner) -> tuple[torch.Tensor, torch.Tensor]:
    """The samples [K, H, D] and prefilter verdicts [K] of the first iteration of the planner's next `plan()`
    from a reset (the mean back to its initial action, the noise to its seed); the planner is reset again after."""
    planner.reset()
    samples, accepted = planner.mppi.sample(planner._accept)
    planner.reset()
    return samples, torch.as_tensor(accepted, dtype=torch.bool)


def sample_costs(
    planner: Planner,
    state: HairState,
    samples: torch.Tensor,
    accepted: torch.Tensor,
    strands: np.ndarray | None = None,
) -> np.ndarray:
    """The planner's objective [K] (mean cost over the horizon of the model's predictions from `state`, inf where
    not accepted) of samples [K, H, D], without the robot checks (they depend on the action only)."""
    state, strands = planner._check_inputs(state, strands)
    objective, _ = planner._evaluate(state, strands, samples, accepted)
    return objective.numpy()


def cost_rank_agreement(
    planner: Planner,
    reference: HairState,
    other: HairState,
    *,
    samples: tuple[torch.Tensor, torch.Tensor] | None = None,
    reference_costs: np.ndarray | None = None,
) -> tuple[RankAgreement, np.ndarray, np.ndarray]:
    """Score the same samples (default: `first_samples(planner)`) from both states -> (agreement, reference costs
    [K], other costs [K]). reference_costs: the reference state's costs of these samples, when already known."""
    u, ok = first_samples(planner) if samples is None else samples
    a = sample_costs(planner, reference, u, ok) if reference_costs is None else np.asarray(reference_costs)
    b = sample_costs(planner, other, u, ok)
    return rank_agreement(a, b), a, b
