"""MPPI: weights hand-checked, convergence on a toy quadratic, determinism, lazy confirmation, bad configs."""

from __future__ import annotations

import math

import pytest
import torch

from hairbot.errors import ConfigError
from hairbot.planning.mppi import MPPI, MPPIConfig, lazy_confirm, mppi_weights

LOWER = torch.tensor([-1.0, -2.0, -180.0])
UPPER = torch.tensor([1.0, 2.0, 180.0])
PERIODIC = torch.tensor([False, False, True])


def test_weights_are_the_softmax_of_the_shifted_costs_and_sum_to_one():
    costs = torch.tensor([3.0, 1.0, 2.0], dtype=torch.float64)
    w = mppi_weights(costs, temperature=0.5)
    raw = [math.exp(-(c - 1.0) / 0.5) for c in (3.0, 1.0, 2.0)]  # by hand: e^-4, 1, e^-2
    assert w.tolist() == pytest.approx([r / sum(raw) for r in raw], rel=1e-12)
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-12)
    w = mppi_weights(torch.tensor([math.inf, 2.0, math.inf], dtype=torch.float64), 1.0)
    assert w.tolist() == [0.0, 1.0, 0.0]
    assert mppi_weights(torch.full((3,), math.inf, dtype=torch.float64), 1.0).sum() == 0


def test_the_update_is_the_weighted_mean_of_the_noise_on_three_samples():
    cfg = MPPIConfig(num_samples=3, horizon=1, noise_sigma=(0.1, 0.1, 1.0), temperature=1.0)
    mppi = MPPI(cfg, LOWER, UPPER, PERIODIC)
    samples = torch.tensor([[[0.0, 0.0, 0.0]], [[0.5, 1.0, 10.0]], [[-0.5, 0.0, 179.0]]], dtype=torch.float64)
    costs = torch.tensor([1.0, 0.0, 2.0], dtype=torch.float64)
    w = mppi.update(samples, costs)
    e = [math.exp(-1.0), 1.0, math.exp(-2.0)]
    w_hand = [x / sum(e) for x in e]
    assert w.tolist() == pytest.approx(w_hand)
    # The heading of sample 2 (179 deg) is -181 deg from the mean the short way round: noise -181 wraps to 179.
    heading = w_hand[1] * 10.0 + w_hand[2] * 179.0
    expected = [w_hand[1] * 0.5 - w_hand[2] * 0.5, w_hand[1] * 1.0, heading]
    assert mppi.mean[0].tolist() == pytest.approx(expected)


def quadratic(target: torch.Tensor):
    def cost(u: torch.Tensor) -> torch.Tensor:  # [K, H, D] -> [K]
        return (((u - target) / (UPPER - LOWER)) ** 2).sum((-1, -2))

    return cost


def test_mppi_converges_toward_the_minimum_of_a_quadratic():
    target = torch.tensor([0.6, -1.2, 90.0], dtype=torch.float64)
    cfg = MPPIConfig(num_samples=48, horizon=2, iterations=1, noise_sigma=(0.3, 0.6, 40.0), temperature=0.01)
    mppi = MPPI(cfg, LOWER, UPPER, PERIODIC)
    cost = quadratic(target)
    start = float(cost(mppi.mean[None]))
    for _ in range(30):
        samples, ok = mppi.sample()
        assert ok.all() and samples.shape == (48, 2, 3)
        assert bool((samples >= LOWER).all() and (samples <= UPPER).all())
        w = mppi.update(samples, cost(samples))
        assert float(w.sum()) == pytest.approx(1.0)
    end = float(cost(mppi.mean[None]))
    assert end < 0.01 * start
    assert (mppi.mean - target).abs().div(UPPER - LOWER).max() < 0.05


def test_same_seed_same_samples_and_reset_restarts_them():
    cfg = MPPIConfig(num_samples=8, horizon=2, noise_sigma=(0.3, 0.6, 40.0), seed=3)
    a, b = MPPI(cfg, LOWER, UPPER, PERIODIC), MPPI(cfg, LOWER, UPPER, PERIODIC)
    sa, sb = a.sample()[0], b.sample()[0]
    assert torch.equal(sa, sb)
    assert torch.equal(sa[0], a.mean)  # sample 0 is the mean
    a.reset()
    assert torch.equal(a.sample()[0], sa)
    other = MPPI(MPPIConfig(num_samples=8, horizon=2, noise_sigma=(0.3, 0.6, 40.0), seed=4), LOWER, UPPER, PERIODIC)
    assert not torch.equal(other.sample()[0], sa)


def test_rejected_samples_are_redrawn_and_shift_repeats_the_last_step():
    cfg = MPPIConfig(num_samples=16, horizon=2, noise_sigma=(0.5, 0.5, 10.0), max_resample=20)
    mppi = MPPI(cfg, LOWER, UPPER, PERIODIC)
    samples, ok = mppi.sample(lambda u: (u[:, :, 0] <= 0.0).all(-1))
    assert ok.all() and bool((samples[:, :, 0] <= 0.0).all())
    mppi.mean = torch.tensor([[0.1, 0.2, 3.0], [0.4, 0.5, 6.0]], dtype=torch.float64)
    mppi.shift()
    assert mppi.mean.tolist() == [[0.4, 0.5, 6.0], [0.4, 0.5, 6.0]]


def test_lazy_confirm_checks_in_cost_order_and_stops_when_the_rest_weighs_nothing():
    costs = torch.tensor([5.0, 0.0, 1.0, 0.5, math.inf, 9.0], dtype=torch.float64)
    checked = []

    def confirm(k: int) -> bool:
        checked.append(k)
        return k != 1  # the cheapest sample is infeasible

    out = lazy_confirm(costs, confirm, temperature=0.1, tolerance=1e-3)
    assert checked == [1, 3, 2]  # 5.0 and 9.0 weigh < 1e-3 of the confirmed samples: never checked
    assert out.tolist() == [math.inf, math.inf, 1.0, 0.5, math.inf, math.inf]
    checked.clear()
    everything = lazy_confirm(costs, confirm, temperature=0.1, tolerance=0.0)
    assert sorted(checked) == [0, 1, 2, 3, 5] and everything[5] == 9.0


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"num_samples": 0}, "num_samples"),
        ({"temperature": -1.0}, "temperature"),
        ({"temperature": 0.0}, "temperature"),
        ({"horizon": 0}, "horizon"),
        ({"iterations": 0}, "iterations"),
        ({"noise_sigma": (0.1, -0.2, 1.0)}, "noise_sigma"),
        ({"weight_tolerance": 1.0}, "weight_tolerance"),
    ],
)
def test_bad_config_values_name_the_field_and_the_expectation(changes, field):
    with pytest.raises(ConfigError, match=rf"^MPPIConfig\.{field}: expected .*, got ") as info:
        MPPI(MPPIConfig(**{"noise_sigma": (0.1, 0.1, 1.0), **changes}), LOWER, UPPER)
    assert "\n" not in str(info.value)


def test_noise_sigma_must_match_the_action_dimension():
    with pytest.raises(ConfigError, match=r"MPPIConfig\.noise_sigma: expected 3 values"):
        MPPI(MPPIConfig(noise_sigma=(0.1, 0.1)), LOWER, UPPER)
