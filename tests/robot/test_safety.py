"""The safety layer: keep-out zones, speed cap, workspace, joint limits, hair force."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.errors import ConfigError, SafetyViolation
from hairbot.head import EYE_CENTERS, EYE_RADIUS, default_head
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.model import REPO_ROOT, default_robot
from hairbot.robot.plan import PlanConfig, plan_stroke
from hairbot.robot.safety import (
    SafetyConfig,
    arm_geometry,
    check_hair_force,
    check_trajectory,
    head_distance,
)
from hairbot.stroke import Stroke

EXAMPLE = REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"


@pytest.fixture(scope="module")
def example():
    return plan_stroke(Stroke.load(EXAMPLE))


def eye_stroke() -> Stroke:
    """A stroke across the face in front of the eyes: 4 to 5 cm from the eye centres, outside the face margin
    at the eyes themselves."""
    x = np.linspace(0.07, -0.07, 8)
    tips = np.stack([x, np.full(8, 0.135), np.full(8, 0.01)], 1)
    axes = np.tile([0.0, 1.0, 0.3], (8, 1))
    return Stroke.from_tips(tips, axes, 0.05)


def test_example_stroke_passes_every_rule(example):
    assert example.passed, "\n".join(example.report.lines())
    rules = {c.rule for c in example.report.checks}
    assert {
        "eye_keepout",
        "face_keepout",
        "tool_speed_near_head",
        "workspace",
        "joint_position",
        "joint_velocity",
        "joint_acceleration",
        "joint_jerk",
        "hair_force",
        "link_head_clearance",
        "table_clearance",
        "tool_tip_in_head",
        "tool_shaft_clearance",
        "path_tracking",
    } <= rules
    eye = example.report.get("eye_keepout")
    # The reported value is the true minimum over the samples (recomputed here from the tool tips).
    tip_eye = np.linalg.norm(example.tool_tip_head[:, None] - EYE_CENTERS[None], axis=-1).min() - 0.004
    assert eye.value <= tip_eye + 1e-12 and eye.value >= EYE_RADIUS + SafetyConfig().eye_margin_m


def test_stroke_through_the_eye_keepout_is_rejected():
    stroke = eye_stroke()
    checked = plan_stroke(stroke, raise_on_violation=False)
    eye = checked.report.get("eye_keepout")
    assert not eye.passed
    limit = EYE_RADIUS + SafetyConfig().eye_margin_m
    assert eye.limit == pytest.approx(limit) and eye.value < limit
    # The sample named is where some point really is that close: the tool tip there is within the zone + the
    # tool's length, and the value matches the geometry recomputed at that sample.
    geo = arm_geometry(checked_robot(), checked.q[eye.sample : eye.sample + 1])
    pts = np.concatenate([geo.points[0], geo.tip], axis=0)
    r = np.concatenate([geo.radius, [0.004]])
    d = (np.linalg.norm(pts[:, None] - EYE_CENTERS[None], axis=-1).min(axis=1) - r).min()
    assert d == pytest.approx(eye.value, abs=1e-9)
    with pytest.raises(SafetyViolation) as info:
        plan_stroke(stroke)
    assert info.value.rule == "eye_keepout"
    assert info.value.sample == eye.sample
    assert info.value.value == pytest.approx(eye.value) and info.value.limit == pytest.approx(limit)


def checked_robot():
    return default_robot()


def test_tool_speed_cap_near_the_head():
    stroke = Stroke.load(EXAMPLE)
    # The example runs at 8 cm/s; a 3 cm/s cap near the head must reject it when the planner may not slow down.
    cap = 0.03
    strict = PlanConfig(fit_speed_cap=False, safety=SafetyConfig(max_tool_speed_near_head_m_s=cap))
    rejected = plan_stroke(stroke, config=strict, raise_on_violation=False)
    speed = rejected.report.get("tool_speed_near_head")
    assert not speed.passed and speed.value > cap and speed.limit == cap
    with pytest.raises(SafetyViolation) as info:
        plan_stroke(stroke, config=strict)
    assert info.value.rule == "tool_speed_near_head" and info.value.sample == speed.sample
    # With fit_speed_cap (the default) the planner slows down until it passes, and says by how much.
    fitted = plan_stroke(stroke, config=PlanConfig(safety=SafetyConfig(max_tool_speed_near_head_m_s=cap)))
    assert fitted.passed
    assert fitted.report.get("tool_speed_near_head").value <= 0.9 * cap * 1.03
    assert fitted.timing_info["stroke"]["stretch"] > 1.5
    assert fitted.timing_info["stroke"]["limited_by"] == "speed cap"
    assert fitted.trajectory.duration_s > rejected.trajectory.duration_s


def test_tip_speed_matches_finite_differences(example):
    # The rule's value is a real speed: recompute the tip speed from the sampled tips.
    tr = example.trajectory
    tip_speed = np.linalg.norm(np.diff(example.tool_tip_head, axis=0), axis=1) * tr.rate_hz
    assert example.report.get("tool_speed").value >= tip_speed.max() - 1e-12
    stroke = example.segment("stroke")
    # Along the stroke the tip moves at most at the stroke's nominal speed (the planner may only slow down).
    nominal = np.linalg.norm(np.diff(example.stroke.tips, axis=0), axis=1).sum() / example.stroke.duration_s
    assert tip_speed[stroke].max() <= 1.5 * nominal


def test_joint_limit_and_workspace_violations(example):
    tr = example.trajectory
    robot = default_robot()
    q = tr.q.copy()
    q[50:60, 4] = uf850.JOINT_UPPER[4] + 0.01
    report = check_trajectory(tr.t, q, tr.qd, tr.qdd, robot)
    pos = report.get("joint_position")
    assert not pos.passed and 50 <= pos.sample < 60 and pos.value == pytest.approx(-0.015, abs=1e-9)
    small = SafetyConfig(workspace_min_head=(-0.05, -0.05, 0.0), workspace_max_head=(0.05, 0.05, 0.2))
    report = check_trajectory(tr.t, tr.q, tr.qd, tr.qdd, robot, small)
    ws = report.get("workspace")
    tip = example.tool_tip_head[ws.sample]
    excess = np.maximum(np.maximum(np.array([-0.05, -0.05, 0.0]) - tip, tip - np.array([0.05, 0.05, 0.2])), 0).max()
    assert not ws.passed and ws.value == pytest.approx(excess)
    # Time compressed 3x: velocities triple, accelerations 9x: the joint rules fail.
    fast = check_trajectory(tr.t / 3, tr.q, tr.qd * 3, tr.qdd * 9, robot)
    assert not fast.get("joint_velocity").passed or not fast.get("joint_acceleration").passed
    assert not fast.get("joint_jerk").passed


def test_hair_force_limit():
    cfg = SafetyConfig()
    assert check_hair_force(None, cfg).skipped
    f = np.full(100, 2.0)
    assert check_hair_force(f, cfg).passed
    f[37] = 12.0
    res = check_hair_force(f, cfg)
    assert not res.passed and res.sample == 37 and res.value == 12.0 and res.limit == 10.0
    vec = np.zeros((10, 3))
    vec[4] = [6.0, 8.0, 0.0]  # |f| = 10 N: at the limit passes
    assert check_hair_force(vec, cfg).passed and check_hair_force(vec, cfg).value == pytest.approx(10.0)
    vec[4] = [6.0, 8.0, 1.0]
    assert not check_hair_force(vec, cfg).passed
    assert SafetyConfig().max_hair_force_n < 65.0  # below ISO/TS 15066's face limit


def test_hair_force_through_check_trajectory(example):
    tr = example.trajectory
    forces = np.zeros(len(tr))
    forces[len(tr) // 2] = 20.0
    report = check_trajectory(tr.t, tr.q, tr.qd, tr.qdd, default_robot(), hair_force_n=forces)
    hf = report.get("hair_force")
    assert not hf.passed and hf.sample == len(tr) // 2
    with pytest.raises(SafetyViolation) as info:
        report.raise_if_failed()
    assert info.value.rule == "hair_force" and info.value.value == 20.0


def test_head_distance_is_exact_near_and_a_lower_bound_far():
    head = default_head()
    rng = np.random.default_rng(0)
    near = rng.uniform(head.bounds[0] - 0.02, head.bounds[1] + 0.02, (2000, 3))
    np.testing.assert_allclose(head_distance(head, near), head.sdf(near), atol=1e-12)
    far = rng.normal(size=(500, 3))
    far = far / np.linalg.norm(far, axis=1, keepdims=True) * rng.uniform(0.3, 2.0, (500, 1))
    verts = head.vertices.astype(np.float64)[::7]
    true = np.sqrt(((far[:, None] - verts[None]) ** 2).sum(-1)).min(axis=1)  # >= the exact distance - 1 mm
    assert (head_distance(head, far) <= true + 1e-9).all()
    assert (head_distance(head, far) > 0).all()


def test_safety_config_validation():
    SafetyConfig().validate()
    for bad in (
        dict(eye_margin_m=-0.01),
        dict(max_tool_speed_near_head_m_s=0.0),
        dict(max_joint_velocity_fraction=2),
        dict(workspace_min_head=(0, 0, 0), workspace_max_head=(0, 1, 1)),
        dict(point_spacing_m=0.0),
    ):
        with pytest.raises(ConfigError):
            SafetyConfig(**bad).validate()


def test_segment_distance_matches_brute_force():
    from hairbot.robot.safety import segment_distance

    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = (rng.normal(size=(200, 3)) for _ in range(4))
    p1[:20] = p0[:20]  # degenerate segments (points)
    q1[10:30] = q0[10:30]
    q1[40:60] = q0[40:60] + 2.0 * (p1[40:60] - p0[40:60])  # parallel
    u = np.linspace(0, 1, 201)
    P = p0[:, None] + u[None, :, None] * (p1 - p0)[:, None]
    Q = q0[:, None] + u[None, :, None] * (q1 - q0)[:, None]
    brute = np.linalg.norm(P[:, :, None] - Q[:, None, :], axis=-1).min(axis=(1, 2))
    d = segment_distance(p0, p1, q0, q1)
    assert (d <= brute + 1e-9).all()  # never more than a sampled pair of points
    assert np.abs(d - brute).max() < 0.02  # and within the sampling error


def test_self_clearance_catches_a_folded_arm(example):
    tr = example.trajectory
    robot = default_robot()
    assert example.report.get("self_clearance").passed
    q = tr.q.copy()
    # Fold the elbow fully and swing the wrist back: the tool ends up at the upper arm.
    q[100:110] = [0.0, 0.0, uf850.JOINT_UPPER[2] - 0.01, 0.0, 0.0, 0.0]
    q[100:110, 4] = -2.0
    report = check_trajectory(tr.t, q, tr.qd, tr.qdd, robot)
    sc = report.get("self_clearance")
    assert not sc.passed and 100 <= sc.sample < 110
