"""Rank agreement of sample costs: hand-computed correlations, ties and unscored samples, and on a tiny planner
the costs are the planner's own objective and a state agrees with itself."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from hairbot import Planner, PlannerConfig
from hairbot.dynamics.protocol import DynamicsModel, Motions
from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.planning import CostConfig, MPPIConfig
from hairbot.planning.ranking import cost_rank_agreement, first_samples, rank_agreement, sample_costs
from hairbot.state import GridConfig, HairState, SegmentConfig, voxelize_strands

GRID = GridConfig(shape=(32, 32, 64), voxel_m=0.0105, origin_m=(-0.168, -0.184, -0.50))
COST = CostConfig(segments=SegmentConfig(num_seeds=64, step_m=0.0105))
ROOT = Path(__file__).resolve().parents[2]


def test_one_swapped_pair_of_four_gives_the_hand_computed_correlations():
    # rho = 1 - 6 sum d^2 / (n (n^2 - 1)) = 1 - 6 * 2 / 60 = 0.8; tau = (5 concordant - 1 discordant) / 6 pairs.
    agreement = rank_agreement(np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 1.0, 3.0, 4.0]))
    assert agreement.spearman == pytest.approx(0.8)
    assert agreement.kendall == pytest.approx(4 / 6)
    assert not agreement.top1 and agreement.regret_m == pytest.approx(1.0) and agreement.samples == 4
    same = rank_agreement(np.array([3.0, 1.0, 2.0]), np.array([30.0, 10.0, 20.0]))  # only the order counts
    assert (same.spearman, same.kendall, same.top1, same.regret_m) == (pytest.approx(1.0), pytest.approx(1.0), True, 0)
    reverse = rank_agreement(np.arange(5.0), -np.arange(5.0))
    assert reverse.spearman == pytest.approx(-1.0) and reverse.kendall == pytest.approx(-1.0)
    assert reverse.regret_m == pytest.approx(4.0)


def test_unscored_samples_are_left_out_and_ties_give_nan():
    a = np.array([1.0, math.inf, 2.0, 3.0, 4.0])
    b = np.array([1.0, 0.0, 2.0, math.inf, 3.0])  # sample 1 and 3 unscored on one side each
    agreement = rank_agreement(a, b)
    assert agreement.samples == 3 and agreement.spearman == pytest.approx(1.0) and agreement.top1
    flat = rank_agreement(np.array([1.0, 2.0, 3.0]), np.full(3, 0.5))  # the identity model's costs all tie
    assert math.isnan(flat.spearman) and math.isnan(flat.kendall) and flat.samples == 3
    assert flat.to_json()["spearman"] is None
    with pytest.raises(ConfigError, match=r"expected two cost vectors \[K\] of one length, got \(3,\) and \(2,\)"):
        rank_agreement(np.zeros(3), np.zeros(2))


class ShiftDynamics(DynamicsModel):
    """A toy model whose prediction depends on the stroke: the state rolled along y by the stroke's y travel,
    in voxels (at most 3), so samples cost differently."""

    name = "shift"
    grid = GRID

    def _predict(self, states: HairState, motions: Motions, strands: np.ndarray | None) -> HairState:
        travel = (motions.tips[:, -1, 1] - motions.tips[:, 0, 1]) / GRID.voxel_m
        shifts = travel.round().clamp(-3, 3).long().tolist()
        occ = torch.stack([torch.roll(o, k, dims=1) for o, k in zip(states.occupancy, shifts)])
        ori = torch.stack([torch.roll(o, k, dims=1) for o, k in zip(states.orientation, shifts)])
        return HairState(occupancy=occ, orientation=ori, grid=GRID)


@pytest.fixture(scope="module")
def planner_and_states():
    hair = make_hairstyle("short_crop", num_strands=30, num_vertices=8, seed=0)
    goal = voxelize_strands(hair.positions, GRID)
    moved = hair.positions.copy()
    moved[:, 2:] += np.array([0.0, 0.01, 0.0], np.float32)
    current = voxelize_strands(moved, GRID)
    config = PlannerConfig(mppi=MPPIConfig(num_samples=8, horizon=1, iterations=1, weight_tolerance=0.0), cost=COST)
    return Planner(ShiftDynamics(), goal, config), current, goal


def test_the_costs_are_the_planners_own_and_a_state_agrees_with_itself(planner_and_states):
    planner, current, goal = planner_and_states
    samples, accepted = first_samples(planner)
    costs = sample_costs(planner, current, samples, accepted)
    assert costs.shape == (8,) and np.isinf(costs[~accepted.numpy()]).all()
    assert np.ptp(costs[np.isfinite(costs)]) > 0  # the toy model tells the samples apart
    # plan() scores the same first-iteration samples (inf where the robot check rejected them).
    planned = planner.plan(current).sample_costs[0]
    finite = np.isfinite(planned)
    assert finite.any()
    np.testing.assert_allclose(planned[finite], costs[finite], rtol=1e-12)
    agreement, a, b = cost_rank_agreement(planner, current, current)
    assert agreement.spearman == pytest.approx(1.0) and agreement.kendall == pytest.approx(1.0)
    assert agreement.top1 and agreement.regret_m == 0.0
    np.testing.assert_array_equal(a, costs)
    # Another state orders the samples otherwise (here the goal itself), and is scored on the same samples.
    other, _, c = cost_rank_agreement(planner, current, goal, reference_costs=a)
    assert other.samples == agreement.samples and not np.array_equal(c, a)


def test_bench_perception_rank_smoke(tmp_path):
    """tools/bench_perception_rank.py at a tiny size writes the floor and one case, each sample's costs."""
    out = tmp_path / "rank.json"
    args = ["--views", "3", "--styles", "pixie", "--width", "64", "--strands", "40", "--vertices", "8"]
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools/bench_perception_rank.py"), *args, "--samples", "4", "--poses", "sphere"]
        + ["--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["settings"]["views"] == [3] and data["settings"]["model"] == "cpu-small"
    floor, case = data["cases"]  # the shifted-oracle floor first
    assert floor["views_requested"] == 0 and floor["oracle_costs_m"] == case["oracle_costs_m"]
    assert case["style"] == "pixie" and case["views"] == 3 and len(case["oracle_costs_m"]) == 4
    assert case["samples"] >= 3 and -1.0 <= case["spearman"] <= 1.0 and -1.0 <= case["kendall"] <= 1.0
    assert case["regret_m"] >= 0.0 and set(data["means"]["3"]) >= {"spearman", "kendall", "top1", "regret_m"}
    assert "pixie" in done.stdout
