"""The closed-loop episode at a tiny size: errors start at 1.0, every stroke passed the robot checks, the same
seed gives the same episode, and with the simulator as the model each stroke is predicted to improve the hair
and does about what was predicted."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.planning import CASES, ActionConfig, EpisodeConfig, MPPIConfig, PlannerConfig, run_episode
from hairbot.planning.settle import settle_strands
from hairbot.robot import plan_stroke
from hairbot.scene.hair_scene import HairScene
from hairbot.sim.config import SimConfig


def tiny(dynamics: str = "simulator", steps: int = 2, seed: int = 0) -> EpisodeConfig:
    """30 strands x 8 vertices, 4 MPPI samples over a one-step horizon, on the paper's grid (a coarser one
    misses the few moved strands of so sparse a hairstyle)."""
    return EpisodeConfig(
        style="bob_fringe",
        case="easy",
        seed=seed,
        strands=30,
        vertices=8,
        dynamics=dynamics,
        max_steps=steps,
        voxel_points=5000,
        settle_s=0.2,
        replans=1,
        planner=PlannerConfig(
            mppi=MPPIConfig(num_samples=4, horizon=1, iterations=1),
            actions=ActionConfig(speed_m_s=(0.1, 0.12), length_m=(0.04, 0.08)),
        ),
    )


@pytest.fixture(scope="module")
def episode():
    return run_episode(tiny())


def test_an_episode_starts_at_one_and_each_stroke_does_what_its_plan_predicted(episode):
    errors = episode.relative_error
    assert errors[0] == 1.0 and len(errors) == len(episode.steps) + 1 >= 2
    assert all(math.isfinite(e) and e >= 0 for e in errors)
    initial = episode.cd_strand_m[0]
    for before, step in zip(errors, episode.steps):
        predicted = step.plan.cost / initial
        assert predicted < before, "the simulator as the model: every chosen stroke is predicted to improve the hair"
        # At this size (30 strands x 8) a stroke moves a few strands: the executed stroke (the arm's timing, the
        # hair's velocities) lands within a few percent of the model's rollout.
        assert abs(step.relative_error - predicted) < 0.06, (step.relative_error, predicted)
    assert episode.threshold == CASES["easy"].threshold == 0.90
    assert episode.success == (errors[-1] < 0.90) and episode.stopped in ("success", "max_steps")
    assert episode.cd_strand_m[0] > 0 and len(episode.plan_wall_s) == len(episode.steps)
    assert len(episode.mess_strokes) == CASES["easy"].strokes
    assert episode.initial_strands.shape == episode.goal_strands.shape == (30, 8, 3)


def test_every_executed_stroke_passed_the_robot_checks_from_where_the_arm_stood(episode):
    for step in episode.steps:
        checked = step.plan.trajectory
        assert checked.passed and step.execution.completed
        np.testing.assert_array_equal(checked.stroke.tips, step.plan.stroke.tips)
        assert plan_stroke(step.plan.stroke, checked.q_start).passed  # raises on any violation
    starts = [s.plan.trajectory.q_start for s in episode.steps]
    for before, after in zip(episode.steps[:-1], starts[1:]):
        assert np.abs(before.plan.trajectory.q[-1] - after).max() < 0.05  # the arm went on from the last stroke


def test_the_json_has_the_documented_keys_and_types(episode):
    doc = episode.to_json()
    assert isinstance(doc["relative_error"], list) and doc["relative_error"][0] == 1.0
    assert isinstance(doc["success"], bool) and isinstance(doc["threshold"], float)
    assert isinstance(doc["plan_wall_s"], list) and len(doc["plan_wall_s"]) == len(doc["strokes"])
    for stroke in doc["strokes"]:
        assert stroke["frame"] == "head" and len(stroke["poses"]) >= 2 and set(stroke["poses"][0]) == {"tip", "axis"}
    assert doc["settings"]["mppi"]["num_samples"] == 4 and doc["settings"]["case"]["strokes"] == 1


def test_the_same_seed_gives_the_same_episode(episode):
    again = run_episode(tiny(dynamics="identity", steps=1))
    twice = run_episode(tiny(dynamics="identity", steps=1))
    np.testing.assert_array_equal(again.initial_strands, twice.initial_strands)
    np.testing.assert_array_equal(again.steps[0].plan.params, twice.steps[0].plan.params)
    np.testing.assert_array_equal(again.final_strands, twice.final_strands)
    assert again.relative_error == twice.relative_error
    # The messing does not depend on the model: the simulator episode started from the same hair.
    np.testing.assert_array_equal(again.initial_strands, episode.initial_strands)


def test_the_goal_is_the_hair_settled_under_gravity_and_the_episode_starts_from_it(episode):
    assert episode.config.gravity_mode == "always" and episode.config.settles  # the default
    procedural = make_hairstyle("bob_fringe", num_strands=30, num_vertices=8, seed=0).positions
    sag = np.linalg.norm(episode.goal_strands - procedural, axis=-1)
    assert sag.max() > 0.005  # gravity moved the hair from the procedural shape
    np.testing.assert_array_equal(episode.goal_strands[:, :2], procedural[:, :2])  # roots (clamped) stay
    off = run_episode(replace(tiny(dynamics="identity", steps=1), gravity_mode="off"))
    np.testing.assert_array_equal(off.goal_strands, procedural)  # "off" keeps the procedural goal


def test_the_settled_hair_is_an_equilibrium_under_gravity_with_its_roots_unchanged():
    """One more second of the scene's hair (gravity always, the procedural rest shape, no comb contact) from
    the settled strands moves them < 1 mm."""
    hair = make_hairstyle("bob_fringe", num_strands=12, num_vertices=8, seed=0)
    sim = SimConfig.preset("cpu-small").replace(gravity_mode="always")
    settled = settle_strands(hair.positions, sim, twist_gap=hair.twist_gap)
    assert np.isfinite(settled).all() and settled.shape == hair.positions.shape
    np.testing.assert_array_equal(settled[:, :2], hair.positions[:, :2])  # the roots and clamped first segments
    scene = HairScene(hair, sim)
    scene.set_hair_positions(settled)
    np.testing.assert_allclose(scene.hair_positions(), settled, atol=1e-6)
    np.testing.assert_allclose(scene.solver.rest_positions()[0], hair.positions, atol=1e-6)  # rest: procedural
    for _ in range(round(1.0 / scene.dt)):
        scene.step()
    assert np.linalg.norm(scene.hair_positions() - settled, axis=-1).max() < 1e-3


def test_bad_config_values_are_one_line_errors():
    for change, pattern in (
        ({"case": "messy"}, r"^EpisodeConfig\.case: expected one of easy, medium, hard"),
        ({"max_steps": 0}, r"^EpisodeConfig\.max_steps: expected"),
        ({"threshold": 1.5}, r"^EpisodeConfig\.threshold: expected"),
        ({"dynamics": "neural"}, r"^EpisodeConfig\.dynamics: expected"),
        ({"settle_s_gravity": -1.0}, r"^EpisodeConfig\.settle_s_gravity: expected"),
        ({"style": "mohawk"}, "mohawk"),
    ):
        with pytest.raises(ConfigError, match=pattern) as info:
            EpisodeConfig(**change).validate()
        assert "\n" not in str(info.value)


def test_an_episode_plans_with_learned_weights_on_their_grid(tmp_path):
    from hairbot.dynamics.learned import LearnedDynamics

    folder = LearnedDynamics.from_config("tiny").save(tmp_path / "tiny")
    episode = run_episode(replace(tiny(steps=1), dynamics="learned", model=str(folder)))
    grid = LearnedDynamics.load(folder).grid
    assert episode.goal_state.grid == grid and episode.initial_state.grid == grid != tiny().grid
    assert len(episode.steps) == 1 and episode.steps[0].plan.trajectory.passed
    assert episode.to_json()["settings"]["model"] == str(folder)
    with pytest.raises(ConfigError, match="dynamics"):
        replace(tiny(), dynamics="neural").validate()


def test_with_estimated_perception_the_planner_sees_the_estimate_and_the_error_is_measured_on_the_truth():
    config = replace(tiny(dynamics="identity", steps=1), perception="estimated", perception_views=4)
    from hairbot.planning import Episode

    episode = Episode(config)
    episode.mess()
    truth = episode.truth(episode.initial_strands)
    assert episode.initial_state is not episode.state
    np.testing.assert_array_equal(episode.initial_state.occupancy, truth.occupancy)  # the error's reference
    assert episode.state.occupancy.any() and not np.array_equal(episode.state.occupancy, truth.occupancy)
    step = episode.step()
    assert step is not None and step.cd_strand_m == pytest.approx(episode.cost(episode.truth(step.strands)))
    assert episode.result().to_json()["settings"]["perception"] == "estimated"
