"""The coupled scene: the arm executes a planned stroke, the hair follows the simulated comb."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.executors import ExecutionError
from hairbot.executors.sim import SimExecutor
from hairbot.hair.styles import make_hairstyle
from hairbot.robot import SafetyConfig, plan_stroke
from hairbot.scene import HairScene
from hairbot.sim import SimConfig, checks
from hairbot.stroke import scalp_stroke


@pytest.fixture(scope="module")
def hair():
    return make_hairstyle("short_crop", num_strands=70, num_vertices=16, seed=0)


def short_stroke(scene: HairScene):
    return scalp_stroke(scene.solver.head, [0.55, 0.6, 1.0], [0.55, -0.6, 1.0], poses=5)


def execute(hair, **safety):
    scene = HairScene(hair, SimConfig.preset("cpu-small"))
    checked = plan_stroke(short_stroke(scene), scene.arm_qpos)
    result = SimExecutor(scene, SafetyConfig(**safety) if safety else None).execute(checked)
    return scene, checked, result


@pytest.fixture(scope="module")
def executed(hair):
    return execute(hair)


def test_tool_pose_is_the_arms_forward_kinematics(hair):
    scene = HairScene(hair)
    tip, axis = scene.tool_pose("world")
    flange = scene.data.site("attachment_site")
    flange_z = flange.xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(tip, flange.xpos + 0.16 * flange_z, atol=1e-9)
    np.testing.assert_allclose(axis, -flange_z, atol=1e-12)
    tip_h, _ = scene.tool_pose("head")
    np.testing.assert_allclose(tip_h, tip - scene.T_world_head()[:3, 3], atol=1e-12)  # the head is upright


def test_stroke_moves_strands_near_the_comb_and_leaves_far_ones_still(hair, executed):
    scene, checked, result = executed
    assert result.completed, result.aborted_reason
    x = scene.hair_positions()
    moved = checks.strand_displacement(x, hair.positions)
    path = checked.tool_tip_head[::5]  # the comb's whole path: descent, stroke, retreat
    gap = np.linalg.norm(hair.positions[:, :, None] - path[None, None], axis=-1).min(axis=(1, 2))
    near, far = gap < 0.025, gap > 0.08
    assert near.sum() >= 3 and far.sum() >= 10
    assert np.median(moved[near]) > 0.005, "strands the comb passes through should move"
    assert moved[far].max() < 1e-3, f"strands 8 cm from the comb moved up to {moved[far].max() * 1e3:.2f} mm"
    assert checks.head_penetration(scene.solver.head, x) < 1e-3
    force = np.linalg.norm(result.data["hair_force_n"], axis=1)
    assert force.max() > 0.0 and len(force) == result.duration_s / scene.dt


def test_the_same_stroke_gives_the_same_hair(hair, executed):
    scene, _, _ = executed
    again, _, _ = execute(hair)
    assert np.array_equal(scene.hair_positions(), again.hair_positions())


def test_force_limit_aborts_the_run(hair):
    _, _, result = execute(hair, max_hair_force_n=1e-9)
    assert not result.completed and "hair_force" in result.aborted_reason


def test_refuses_a_trajectory_that_does_not_start_at_the_arm(hair):
    scene = HairScene(hair)
    checked = plan_stroke(short_stroke(scene), scene.arm_qpos)
    scene.set_arm_qpos(scene.arm_qpos + 0.1)
    with pytest.raises(ExecutionError, match="from the trajectory's start"):
        SimExecutor(scene).execute(checked)


def test_cosserat_hair_can_be_placed_and_run_on():
    """The `physical` preset's hair placed elsewhere (a settled copy): positions taken exactly, frames turned
    with the segments, and the coupled scene steps on from it."""
    hair = make_hairstyle("bob_fringe", num_strands=6, num_vertices=8, seed=0)
    scene = HairScene(hair, SimConfig.preset("physical"))
    moved = scene.hair_positions().copy()
    moved[:, 2:, 2] -= 0.002 * np.arange(1, moved.shape[1] - 1)  # a sag growing toward the tips
    scene.set_hair_positions(moved)
    np.testing.assert_allclose(scene.hair_positions(), moved, atol=1e-6)
    for _ in range(10):
        scene.step()
    assert np.isfinite(scene.hair_positions()).all()
