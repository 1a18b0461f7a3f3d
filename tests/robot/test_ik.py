"""Inverse kinematics: reachable tool poses are reached, unreachable ones are reported, limits hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hairbot.errors import UnreachablePose
from hairbot.head import default_head
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.ik import IKConfig, StrokeIK, flange_targets, interpolate_poses
from hairbot.robot.kinematics import tool_tip_and_axis
from hairbot.robot.model import REPO_ROOT, RobotModel, default_robot
from hairbot.robot.plan import plan_stroke
from hairbot.stroke import Stroke

EXAMPLE = REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return default_robot()


@pytest.fixture(scope="module")
def ik(robot) -> StrokeIK:
    return StrokeIK(robot, IKConfig())


def tool_pose_head(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tip_b, axis_b = tool_tip_and_axis(uf850.dh_flange_pose(q), robot.T_flange_tip)
    T = robot.T_head_base
    return T[:3, :3] @ tip_b + T[:3, 3], T[:3, :3] @ axis_b


def reachable_targets(robot: RobotModel, ik: StrokeIK, n: int, seed: int = 0):
    """Tool poses produced by forward kinematics of configurations around home that are clear of the scene."""
    rng = np.random.default_rng(seed)
    head = default_head()
    out = []
    while len(out) < n:
        q = uf850.HOME_Q + rng.uniform(-0.5, 0.5, 6)
        ik._set_q(q)
        tip, axis = tool_pose_head(robot, q)
        if ik.min_env_distance()[0] > 0.03 and head.sdf(tip[None])[0] > 0.03:
            out.append((q, tip, axis))
    return out


def test_reaches_reachable_targets_within_1mm_1deg(robot, ik):
    for _q_true, tip, axis in reachable_targets(robot, ik, 12):
        res = ik.solve(uf850.HOME_Q, tip[None], axis[None], np.array([0.1]))
        q = res.q[0]
        tip_ik, axis_ik = tool_pose_head(robot, q)  # independent check through the DH formula
        assert np.linalg.norm(tip_ik - tip) < 1e-3
        assert math.degrees(math.acos(np.clip(axis_ik @ axis, -1, 1))) < 1.0
        assert res.position_error_m[0] < 1e-4  # converged well inside the tolerance
        assert (q >= uf850.JOINT_LOWER).all() and (q <= uf850.JOINT_UPPER).all()


def test_flange_targets_match_forward_kinematics(robot):
    for q in np.random.default_rng(1).uniform(uf850.JOINT_LOWER, uf850.JOINT_UPPER, (10, 6)):
        T = uf850.dh_flange_pose(q)
        tip, axis = tool_tip_and_axis(T, robot.T_flange_tip)
        p, z = flange_targets(tip[None], axis[None], robot.T_flange_tip)
        np.testing.assert_allclose(p[0], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(z[0], T[:3, 2], atol=1e-12)


def test_pose_two_metres_away_is_unreachable(robot, ik):
    tip = np.array([0.0, 2.0, 0.2])
    with pytest.raises(UnreachablePose) as info:
        ik.solve(uf850.HOME_Q, tip[None], np.array([[0.0, 0.0, 1.0]]), np.array([0.1]))
    assert info.value.index == 0
    assert info.value.residual > 1.0  # metres beyond the reach
    assert "reach" in str(info.value)


def test_pose_inside_the_head_is_unreachable(ik):
    with pytest.raises(UnreachablePose) as info:
        ik.solve(uf850.HOME_Q, np.array([[0.0, 0.0, 0.05]]), np.array([[0.0, 0.0, 1.0]]), np.array([0.1]))
    assert info.value.index == 0
    assert info.value.residual == pytest.approx(-default_head().sdf(np.array([[0.0, 0.0, 0.05]]))[0], rel=1e-6)
    assert "inside the head" in str(info.value)


def test_stroke_with_an_unreachable_pose_names_its_index():
    stroke = Stroke.load(EXAMPLE)
    tips = stroke.tips.copy()
    tips[9] = [0.0, 0.0, 0.02]  # deep inside the head
    bad = Stroke(tips=tips, axes=stroke.axes, duration_s=stroke.duration_s)
    with pytest.raises(UnreachablePose) as info:
        plan_stroke(bad)
    assert info.value.index == 9


def test_blocked_pose_fails_loudly_instead_of_colliding(robot, ik):
    # The tool tip just above the crown with the tool pointing down through the head: the flange (16 cm back
    # along the axis) would be inside the head. Collision avoidance keeps the arm out, so the IK must fail.
    tip = np.array([0.0, 0.0, 0.125])
    axis = np.array([0.0, 0.0, -1.0])
    with pytest.raises(UnreachablePose) as info:
        ik.solve(uf850.HOME_Q, tip[None], axis[None], np.array([0.1]))
    assert info.value.index == 0 and info.value.residual > 1e-3
    dist, _ = ik.min_env_distance()
    assert dist > 0.0  # whatever it reached, it did not penetrate the scene


def test_joint_limits_hold_with_margin(ik):
    # A pose whose natural solution needs joint5 beyond its limit: the result stays inside the limits or fails.
    margin = ik.config.joint_limit_margin_rad
    rng = np.random.default_rng(2)
    for _ in range(10):
        tip = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.15, 0.35)])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        try:
            res = ik.solve(uf850.HOME_Q, tip[None], axis[None], np.array([0.1]))
        except UnreachablePose:
            q = ik._q()
        else:
            q = res.q[0]
        assert (q >= uf850.JOINT_LOWER + margin - 1e-6).all() and (q <= uf850.JOINT_UPPER - margin + 1e-6).all()


def test_interpolate_poses_bounds_steps_and_keeps_key_poses():
    stroke = Stroke.load(EXAMPLE)
    for smooth in (False, True):
        tips, axes, key, tau = interpolate_poses(
            stroke.tips, stroke.axes, 0.004, math.radians(2.0), times=stroke.times, smooth=smooth
        )
        np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-12)
        last = np.r_[np.flatnonzero(np.diff(key)), len(key) - 1]  # the last sub-target of each key = the key pose
        np.testing.assert_allclose(tips[last], stroke.tips, atol=1e-12)
        np.testing.assert_allclose(tau[last], stroke.times, atol=1e-12)
        assert (np.diff(tau) > 0).all()
        if not smooth:
            assert np.linalg.norm(np.diff(tips, axis=0), axis=1).max() <= 0.004 + 1e-12
            cos = np.clip((axes[1:] * axes[:-1]).sum(1), -1, 1)
            assert np.degrees(np.arccos(cos)).max() <= 2.0 + 1e-9


def test_stroke_tracking_is_continuous_and_accurate(robot, ik):
    stroke = Stroke.load(EXAMPLE)
    tips, axes, key, tau = interpolate_poses(
        stroke.tips, stroke.axes, 0.01, math.radians(5), times=stroke.times, smooth=True
    )
    res = ik.solve(uf850.HOME_Q, tips, axes, np.r_[0.1, np.diff(tau)], key)
    assert res.position_error_m.max() < 1e-3 and np.degrees(res.axis_error_rad.max()) < 1.0
    for q, tip, axis in zip(res.q, tips, axes):
        tip_fk, axis_fk = tool_pose_head(robot, q)
        assert np.linalg.norm(tip_fk - tip) < 1e-3
        assert axis_fk @ axis > math.cos(math.radians(1.0))
    # No wrist flips: neighbouring sub-targets (about 1 cm apart) need small joint changes.
    assert np.abs(np.diff(res.q[1:], axis=0)).max() < 0.15
    ik._set_q(res.q[-1])
    assert ik.min_env_distance()[0] >= ik.config.collision_margin_m - 2e-3


def test_bench_script_runs_at_tiny_size(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(REPO_ROOT / "tools" / "bench_ik.py"),
            "--strokes",
            "2",
            "--repeat",
            "1",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO_ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert set(report["scenarios"]) == {"home", "chained", "stroke_only"}
    for res in report["scenarios"].values():
        assert res["planned"] == 2
        st = res["stats"]
        assert st["total"]["median"] >= st["ik"]["median"] > 0 and st["samples"]["median"] > 10
