"""The rule-based baseline: the difference map of line angles, and strokes that comb a wrongly oriented patch
back along the goal's flow, robot-checked."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.planning.planner import PlanningError
from hairbot.planning.rule_based import RuleBasedConfig, RuleBasedPlanner, ScalpMap, line_difference
from hairbot.state.grid import GridConfig, HairState, canonical_sign

GRID = GridConfig()
PATCH = (90.0, -60.0, 12.0)
"""(polar, azimuth, half width) of the wrongly oriented patch on the back of the head, degrees."""


def test_line_difference_treats_lines_as_undirected():
    a = np.array([10.0, 0.0, 45.0, np.nan, np.nan])
    b = np.array([170.0, 90.0, 45.0, 30.0, np.nan])
    np.testing.assert_allclose(line_difference(a, b), [20.0, 90.0, 0.0, 90.0, 0.0])


@pytest.fixture(scope="module")
def scalp():
    return ScalpMap(RuleBasedConfig(), GRID)


def shell_state(scalp: ScalpMap, turned: bool) -> tuple[HairState, np.ndarray, np.ndarray]:
    """Hair 8-12 mm above the scalp flowing down the head; with `turned`, the PATCH's lines turned 90 degrees
    in the tangent plane -> (state, patch mask [P, A], the downward tangents [P, A, 3])."""
    up = np.array([0.0, 0.0, 1.0])
    down = -(up - (scalp.normal @ up)[..., None] * scalp.normal)
    down /= np.linalg.norm(down, axis=-1, keepdims=True)
    polar, azimuth = np.meshgrid(scalp.polar, scalp.azimuth, indexing="ij")
    patch = (np.abs(polar - PATCH[0]) < PATCH[2]) & (np.abs(azimuth - PATCH[1]) < PATCH[2])
    lines = down.copy()
    if turned:
        lines[patch] = np.cross(scalp.normal, down)[patch]
    occupancy = np.zeros(GRID.shape, bool)
    orientation = np.zeros(GRID.shape + (3,), np.float32)
    for depth in (0.008, 0.012):
        index, inside = GRID.world_to_index(scalp.surface + scalp.normal * depth)
        i, j, k = index[inside].T
        occupancy[i, j, k] = True
        orientation[i, j, k] = canonical_sign(lines[inside]).astype(np.float32)
    return HairState(occupancy=occupancy, orientation=orientation, grid=GRID), patch, down


def test_the_difference_map_marks_the_turned_patch(scalp):
    goal, patch, _ = shell_state(scalp, turned=False)
    current, _, _ = shell_state(scalp, turned=True)
    diff = RuleBasedPlanner(goal).difference(current)
    assert diff[patch].mean() > 80.0 and diff[~patch].max() < 1.0


def test_the_stroke_combs_the_patch_down_along_the_goal_flow_and_passed_the_robot_checks(scalp):
    goal, patch, down = shell_state(scalp, turned=False)
    current, _, _ = shell_state(scalp, turned=True)
    planner = RuleBasedPlanner(goal)
    plan = planner.plan(current)
    assert plan.trajectory.passed and plan.predicted_state is current and np.isnan(plan.cost)
    centre = np.unravel_index(
        np.argmin(np.abs(scalp.polar[:, None] - PATCH[0]) + np.abs(scalp.azimuth - PATCH[1])), patch.shape
    )
    tips = plan.stroke.tips
    nearest = np.argmin(np.linalg.norm(tips - scalp.surface[centre], axis=-1))
    assert np.linalg.norm(tips[nearest] - scalp.surface[centre]) < 0.02, "the comb passes over the patch"
    direction = tips[min(nearest + 1, len(tips) - 1)] - tips[max(nearest - 1, 0)]
    assert direction @ down[centre] > 0.7 * np.linalg.norm(direction), "it combs down the head there"
    again = RuleBasedPlanner(goal).plan(current)
    np.testing.assert_array_equal(again.params, plan.params)  # seeded


def test_maps_that_agree_everywhere_are_a_planning_error(scalp):
    goal, _, _ = shell_state(scalp, turned=False)
    with pytest.raises(PlanningError, match="agree everywhere"):
        RuleBasedPlanner(goal).plan(goal)


def test_an_episode_runs_with_the_rule_based_planner():
    from dataclasses import replace

    from hairbot.planning import run_episode
    from tests.planning.test_episode import tiny

    # 100 strands: the 30 of `tiny` leave the visible hair of the messed and the goal state the same. At this
    # coarse size (8 vertices) the visible differences lie by the fringe, where every candidate stroke meets
    # the face keep-out: the episode stops with the planner's reason.
    result = run_episode(replace(tiny(steps=1), method="rule_based", strands=100))
    assert result.relative_error[0] == 1.0
    for step in result.steps:
        assert step.plan.trajectory.passed and step.execution.completed
    if not result.steps:
        assert result.stopped.startswith("no feasible stroke: RuleBasedPlanner:"), result.stopped
    doc = result.to_json()
    assert doc["method"] == "rule_based" and doc["settings"]["method"] == "rule_based"
    assert all(plan["predicted_cost_m"] is None for plan in doc["plans"])  # the baseline predicts nothing


def test_guided_mppi_tries_the_rule_based_candidates_among_its_samples():
    from dataclasses import replace

    from hairbot.planning import Episode
    from tests.planning.test_episode import tiny

    episode = Episode(replace(tiny(steps=1), strands=100, guided=2))
    episode.mess()
    proposals = episode._proposals()
    assert proposals is not None and proposals.shape[1] == 7 and 1 <= len(proposals) <= 2
    plan = episode.planner.plan(episode.state, episode.scene.hair_positions(), proposals=proposals)
    assert plan.sample_costs.shape == (1, 4) and plan.trajectory.passed
    with pytest.raises(ConfigError, match="proposals"):
        episode.planner.plan(episode.state, episode.scene.hair_positions(), proposals=np.zeros((4, 7)))
    with pytest.raises(ConfigError, match=r"EpisodeConfig\.guided"):
        replace(tiny(), guided=4).validate()
