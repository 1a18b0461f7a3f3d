"""The planner: plans pass the robot checks, identity and simulator dynamics, determinism, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot import Planner, PlannerConfig, PlanResult
from hairbot.dynamics import IdentityDynamics, SimulatorDynamics
from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.planning import ActionConfig, ActionSpace, CostConfig, MPPIConfig, PlanningError
from hairbot.robot import plan_stroke
from hairbot.state import GridConfig, HairState, SegmentConfig, voxelize_strands

GRID = GridConfig(shape=(32, 32, 64), voxel_m=0.0105, origin_m=(-0.168, -0.184, -0.50))
COST = CostConfig(segments=SegmentConfig(num_seeds=96, step_m=0.0105))
KNOWN = [90.0, 0.0, 180.0, 0.08, 0.005, 0.12, 30.0]
"""The stroke that makes the simulator test's goal: crown toward the nape."""


def config(samples: int = 6, iterations: int = 1, horizon: int = 2, seed: int = 0, **more) -> PlannerConfig:
    return PlannerConfig(
        mppi=MPPIConfig(num_samples=samples, iterations=iterations, horizon=horizon, seed=seed), cost=COST, **more
    )


@pytest.fixture(scope="module")
def hair():
    return make_hairstyle("short_crop", num_strands=30, num_vertices=8, seed=0)


@pytest.fixture(scope="module")
def states(hair):
    """(current, goal): the neat crop, and the crop with its strands shifted 1 cm."""
    current = voxelize_strands(hair.positions, GRID)
    moved = hair.positions.copy()
    moved[:, 2:] += np.array([0.0, 0.01, 0.0], np.float32)
    return current, voxelize_strands(moved, GRID)


def test_identity_plan_is_valid_and_costs_what_the_state_costs(states):
    current, goal = states
    planner = Planner(IdentityDynamics(grid=GRID), goal, config(samples=4))
    result = planner.plan(current)
    assert isinstance(result, PlanResult)
    assert result.trajectory.passed and result.trajectory.stroke is not None
    np.testing.assert_array_equal(result.stroke.tips, ActionSpace().decode(result.params[None])[0].tips)
    now = float(planner.cost(HairState.stack([current]))[0])
    assert result.cost == pytest.approx(now, rel=1e-9) and result.objective == pytest.approx(now, rel=1e-9)
    assert torch.equal(result.predicted_state.occupancy, torch.as_tensor(current.occupancy))
    assert result.sample_costs.shape == (1, 4) and result.wall_s > 0
    assert result.sequence.shape == (2, 7)
    # The same seed plans the same stroke; the mean was shifted (warm start) and reset() restores it.
    planner.reset()
    again = Planner(IdentityDynamics(grid=GRID), goal, config(samples=4)).plan(current)
    np.testing.assert_array_equal(again.params, result.params)
    np.testing.assert_array_equal(again.sample_costs, result.sample_costs)


def test_the_planner_never_returns_a_stroke_the_robot_checks_reject(states):
    """Many plans from means spread over the whole box (many infeasible): every result passes plan_stroke."""
    current, goal = states
    space = ActionSpace()
    rng = np.random.default_rng(1)
    rejected = planned = 0
    for seed in range(8):
        initial = tuple(space.lower.numpy() + rng.random(7) * (space.upper - space.lower).numpy())
        planner = Planner(IdentityDynamics(grid=GRID), goal, config(samples=4, horizon=1, seed=seed, initial=initial))
        try:
            result = planner.plan(current)
        except PlanningError:
            continue
        assert result.trajectory.passed
        assert plan_stroke(result.stroke).passed  # raises on any violation
        np.testing.assert_array_equal(result.trajectory.stroke.tips, result.stroke.tips)
        rejected += int(np.isinf(result.sample_costs).sum())
        planned += 1
    assert planned >= 6
    assert rejected > 0  # the test saw infeasible samples and the planner stepped around them


def test_check_steps_all_chains_the_robot_checks_over_the_horizon(states):
    current, goal = states
    planner = Planner(IdentityDynamics(grid=GRID), goal, config(samples=3, check_steps="all"))
    result = planner.plan(current)
    second = ActionSpace().decode(result.sequence[1:])[0]
    assert plan_stroke(second, result.trajectory.q[-1]).passed  # feasible from where the first stroke ends


def test_no_feasible_sample_is_a_planning_error(states):
    current, goal = states
    over_face = ActionConfig(
        polar_deg=(60.0, 60.0), azimuth_deg=(64.0, 65.0), heading_deg=(0.0, 0.0), length_m=(0.12, 0.12)
    )
    planner = Planner(IdentityDynamics(grid=GRID), goal, config(samples=3, actions=over_face))
    with pytest.raises(PlanningError, match="no sampled stroke passed"):
        planner.plan(current)


def test_with_the_simulator_the_plan_approaches_a_goal_a_known_stroke_made(hair):
    model = SimulatorDynamics(hair.positions, grid=GRID, twist_gap=hair.twist_gap)
    current = voxelize_strands(hair.positions, GRID)
    known = ActionSpace().decode(np.array([KNOWN]))
    goal, _ = model.predict_with_strands(HairState.stack([current]), known, strands=hair.positions[None])
    start = (95.0, 10.0, 170.0, 0.08, 0.006, 0.11, 30.0)  # near the known stroke
    planner = Planner(model, goal[0], config(samples=4, initial=start))
    result = planner.plan(current, strands=hair.positions)
    no_op = float(planner.cost(HairState.stack([current]))[0])
    assert result.trajectory.passed
    assert result.cost < 0.5 * no_op
    assert result.predicted_strands.shape == hair.positions.shape


def test_bad_inputs_are_one_line_errors(hair, states):
    current, goal = states
    model = IdentityDynamics(grid=GRID)
    bald = HairState(
        occupancy=np.zeros(GRID.shape, bool), orientation=np.zeros((*GRID.shape, 3), np.float32), grid=GRID
    )
    for call, pattern in (
        (lambda: Planner(model, bald, config()), "the goal state has no hair"),
        (
            lambda: Planner(model, voxelize_strands(hair.positions), config()),
            r"goal's grid \(64, 64, 128\).*model's \(32, 32, 64\)",
        ),
        (lambda: Planner(model, goal, config()).plan(bald), "the state has no hair"),
        (lambda: Planner(SimulatorDynamics(hair.positions, grid=GRID), goal, config()).plan(current), "pass strands"),
        (lambda: Planner(model, goal, config(check_steps="some")), r"^PlannerConfig\.check_steps: expected"),
    ):
        with pytest.raises(ConfigError, match=pattern) as info:
            call()
        assert "\n" not in str(info.value)
