"""MPPI over a box of continuous action parameters: sample around a mean sequence, weight by cost, update.

Paper, appendix "More Details on Closed-loop Hair Styling": at each step the planner samples 48 action
candidates, optimises an action trajectory with MPPI over a two-step horizon and executes the first step.
One iteration (shapes: K samples, H horizon steps, D parameters):

    noise   eps_k ~ N(0, diag(sigma^2))                 [K, H, D]  (sample 0 is the mean itself: eps_0 = 0)
    sample  u_k = clip(mean + eps_k)                    [K, H, D]  (periodic parameters wrap); eps_k := u_k - mean
    cost    c_k = cost_fn(u_k)                          [K]        (inf: infeasible)
    weight  w_k = softmax(-(c_k - min c) / lambda)      [K]        (sums to 1; infeasible samples get 0)
    update  mean <- clip(mean + sum_k w_k eps_k)        [H, D]

`shift()` warm-starts the next step from the mean shifted by one step (the last step repeated), as
pytorch_mppi's `shift_nominal_trajectory`. Samples the caller's cheap `accept` check rejects are redrawn up to
`max_resample` times. An expensive constraint (`confirm`, the robot layer's IK) is checked lazily: samples in
increasing cost until the unchecked rest could carry at most `weight_tolerance` of the weight; the unchecked
rest then counts as infeasible, so every weight sits on a confirmed sample. Deterministic for `seed`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from hairbot.errors import ConfigError, require


@dataclass(kw_only=True, frozen=True)
class MPPIConfig:
    """MPPI settings; the paper gives `num_samples` and `horizon`, the rest are ours."""

    num_samples: int = 48
    """Samples per iteration (the paper's 48), the mean included when `include_mean`."""
    horizon: int = 2
    """Actions per sampled sequence (the paper's two-step horizon; the first is executed)."""
    iterations: int = 3
    """MPPI updates per planning step (ours: the paper does not say)."""
    temperature: float = 5.0e-5
    """lambda of the softmax weights, in cost units (m of CD_strand; ours: a sample 0.05 mm worse weighs 1/e)."""
    noise_sigma: tuple[float, ...] = (15.0, 20.0, 45.0, 0.02, 0.003, 0.02, 8.0)
    """Standard deviation of the noise per action parameter, in its units (ours; `actions.PARAMETERS` order)."""
    include_mean: bool = True
    """Sample 0 of every iteration is the current mean (noise 0), so an update never loses the mean's cost."""
    max_resample: int = 8
    """Redraws of samples the cheap `accept` check rejects; still rejected ones get infinite cost."""
    weight_tolerance: float = 0.01
    """Lazy `confirm`: stop once the unchecked samples could carry at most this fraction of the weight (0:
    check every sample with a non-zero weight)."""
    seed: int = 0
    """Seed of the noise generator (`reset` restarts it)."""

    def validate(self) -> "MPPIConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(isinstance(self.num_samples, int) and self.num_samples >= 1, "num_samples", "an int >= 1")
        need(isinstance(self.horizon, int) and self.horizon >= 1, "horizon", "an int >= 1")
        need(isinstance(self.iterations, int) and self.iterations >= 1, "iterations", "an int >= 1")
        need(math.isfinite(self.temperature) and self.temperature > 0, "temperature", "a finite value > 0")
        need(
            len(self.noise_sigma) > 0 and all(math.isfinite(s) and s >= 0 for s in self.noise_sigma),
            "noise_sigma",
            "a non-empty tuple of finite values >= 0",
        )
        need(isinstance(self.max_resample, int) and self.max_resample >= 0, "max_resample", "an int >= 0")
        need(0.0 <= self.weight_tolerance < 1.0, "weight_tolerance", "in [0, 1)")
        need(isinstance(self.seed, int), "seed", "an int")
        return self


def mppi_weights(costs: torch.Tensor, temperature: float) -> torch.Tensor:
    """softmax(-(costs - min) / temperature) over [K]; infinite costs weigh 0. All infinite: all 0."""
    finite = torch.isfinite(costs)
    best = torch.where(finite, costs, torch.full_like(costs, math.inf)).min()
    raw = torch.where(finite, torch.exp(-(costs - best) / temperature), torch.zeros_like(costs))
    total = raw.sum()
    return raw / total if bool(total > 0) else raw


def lazy_confirm(
    costs: torch.Tensor, confirm: Callable[[int], bool], temperature: float, tolerance: float
) -> torch.Tensor:
    """Costs [K] with the samples that fail `confirm(k)`, or that were never checked, set to inf. Samples are
    checked in increasing cost until the unchecked finite rest could carry at most `tolerance` of the weight
    (relative to the confirmed samples': exp(-(c - c*) / lambda), c* the best confirmed cost)."""
    out = costs.clone()
    order = torch.argsort(costs).tolist()
    best, mass = None, 0.0
    for pos, k in enumerate(order):
        c = float(costs[k])
        if not math.isfinite(c):
            break
        if best is not None:
            rest = costs[order[pos:]]
            rest_mass = float(torch.exp(-(rest[torch.isfinite(rest)] - best) / temperature).sum())
            if rest_mass <= tolerance * mass:
                out[order[pos:]] = math.inf
                break
        if confirm(k):
            best = c if best is None else best
            mass += math.exp(-(c - best) / temperature)
        else:
            out[k] = math.inf
    return out


class MPPI:
    """The sampling optimiser over sequences [H, D] in a box (lower, upper [D]; periodic [D] bool wrap).

    The caller drives it: `samples = mppi.sample(accept)`, costs from its model, `mppi.update(costs)`.
    """

    def __init__(
        self,
        config: MPPIConfig,
        lower: torch.Tensor,
        upper: torch.Tensor,
        periodic: torch.Tensor | None = None,
        *,
        initial: torch.Tensor | None = None,
    ):
        self.config = config.validate()
        self.lower = torch.as_tensor(lower, dtype=torch.float64)  # [D]
        self.upper = torch.as_tensor(upper, dtype=torch.float64)
        dim = self.lower.numel()
        if self.lower.shape != (dim,) or self.upper.shape != (dim,) or not bool((self.upper >= self.lower).all()):
            raise ConfigError(f"MPPI: expected bounds lower <= upper [D], got {self.lower} and {self.upper}")
        self.periodic = torch.zeros(dim, dtype=torch.bool) if periodic is None else torch.as_tensor(periodic)
        if len(config.noise_sigma) != dim:
            raise ConfigError(
                f"MPPIConfig.noise_sigma: expected {dim} values (one per action parameter), got {config.noise_sigma!r}"
            )
        self.sigma = torch.tensor(config.noise_sigma, dtype=torch.float64)  # [D]
        self.span = self.upper - self.lower
        self.initial = (0.5 * (self.lower + self.upper)) if initial is None else torch.as_tensor(initial).double()
        if self.initial.shape != (dim,):
            raise ConfigError(f"MPPI: expected an initial action [{dim}], got shape {tuple(self.initial.shape)}")
        self.generator = torch.Generator()
        self.reset()

    @property
    def dim(self) -> int:
        return self.lower.numel()

    def reset(self) -> None:
        """Mean back to the initial action at every step, noise generator back to its seed."""
        self.mean = self.clip(self.initial.expand(self.config.horizon, -1).clone())  # [H, D]
        self.generator.manual_seed(self.config.seed)

    def clip(self, u: torch.Tensor) -> torch.Tensor:
        """u [..., D] into the box: periodic parameters wrapped, the others clamped."""
        wrapped = self.lower + torch.remainder(u - self.lower, self.span.clamp_min(1e-12))
        return torch.where(self.periodic, wrapped, torch.minimum(torch.maximum(u, self.lower), self.upper))

    def _draw(self, count: int) -> torch.Tensor:
        """[count, H, D] samples around the mean, in the box."""
        noise = torch.randn(count, *self.mean.shape, generator=self.generator, dtype=torch.float64) * self.sigma
        return self.clip(self.mean + noise)

    def sample(self, accept: Callable[[torch.Tensor], torch.Tensor] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(samples [K, H, D], accepted [K] bool). `accept` maps [M, H, D] -> [M] bool (the cheap check);
        rejected samples are redrawn up to `max_resample` times (the mean, sample 0, never is)."""
        k = self.config.num_samples
        lead = 1 if self.config.include_mean else 0
        samples = torch.cat([self.mean[None].expand(lead, -1, -1), self._draw(k - lead)])
        ok = torch.ones(k, dtype=torch.bool) if accept is None else torch.as_tensor(accept(samples), dtype=torch.bool)
        for _ in range(self.config.max_resample if accept is not None else 0):
            redo = (~ok).nonzero().squeeze(-1)
            redo = redo[redo >= lead]
            if len(redo) == 0:
                break
            samples[redo] = self._draw(len(redo))
            ok[redo] = torch.as_tensor(accept(samples[redo]), dtype=torch.bool)
        return samples, ok

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        """mean <- mean + sum_k w_k (u_k - mean), w = `mppi_weights(costs)`; returns w [K]. All samples
        infeasible: the mean stays."""
        weights = mppi_weights(costs.to(torch.float64), self.config.temperature)
        noise = samples - self.mean
        noise = torch.where(self.periodic, noise - self.span * torch.round(noise / self.span.clamp_min(1e-12)), noise)
        self.mean = self.clip(self.mean + torch.einsum("k,khd->hd", weights, noise))
        return weights

    def shift(self) -> None:
        """Warm start for the next step: drop the executed first action, repeat the last."""
        self.mean = torch.cat([self.mean[1:], self.mean[-1:]])
