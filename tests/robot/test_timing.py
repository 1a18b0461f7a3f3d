"""Ruckig timing: every sample within every limit, rest at both ends, waypoints reached."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.assets import REPO_ROOT
from hairbot.errors import ConfigError
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.plan import plan_stroke
from hairbot.robot.timing import (
    JointLimits,
    TimingConfig,
    TimingError,
    _path_profile,
    concatenate,
    move_at_rest,
    ruckig_through_states,
    time_path,
    verify_limits,
)
from hairbot.stroke import Stroke

DT = 0.01
LIMITS = JointLimits.uf850(0.5, 1.0)


def assert_within_limits(q, qd, qdd, limits, dt, rtol=1e-6):
    """Independent of verify_limits: stored derivatives and finite differences of the positions."""
    assert (q >= limits.lower).all() and (q <= limits.upper).all()
    assert (np.abs(qd) <= limits.velocity * (1 + rtol)).all()
    assert (np.abs(qdd) <= limits.acceleration * (1 + rtol)).all()
    assert (np.abs(np.diff(qdd, axis=0)) / dt <= limits.jerk * (1 + rtol)).all()
    # Finite differences of q bound the true derivatives from below: they must respect the limits too.
    assert (np.abs(np.diff(q, axis=0)) / dt <= limits.velocity * (1 + rtol)).all()
    assert (np.abs(np.diff(q, 2, axis=0)) / dt**2 <= limits.acceleration * (1 + rtol)).all()
    assert (np.abs(np.diff(q, 3, axis=0)) / dt**3 <= limits.jerk * (1 + rtol)).all()
    for k in (0, -1):
        assert np.abs(qd[k]).max() < 1e-12 and np.abs(qdd[k]).max() < 1e-12


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, ab = line[:-1], np.diff(line, axis=0)
    u = np.clip(((points[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0, 1)
    return np.linalg.norm(points[:, None] - (a[None] + u[..., None] * ab[None]), axis=-1).min(axis=1)


def smooth_path(n: int = 25, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    amp = rng.uniform(-0.6, 0.6, (1, 6))
    q = uf850.HOME_Q + amp * np.sin(np.pi * s)[:, None] + 0.3 * amp * s[:, None] ** 2
    return q, s * 2.0  # tau: 2 s of nominal path time


def test_time_path_respects_every_limit_and_rests_at_the_ends():
    for seed in range(4):
        q, tau = smooth_path(seed=seed)
        qq, qd, qdd, info = time_path(q, tau, 1.0, 0.3, LIMITS, DT)
        assert_within_limits(qq, qd, qdd, LIMITS, DT)
        np.testing.assert_allclose(qq[0], q[0], atol=1e-12)
        np.testing.assert_allclose(qq[-1], q[-1], atol=1e-12)
        assert info["stretch"] >= 1.0
        # The path is the spline through the waypoints: the sampled polyline passes every waypoint closely.
        assert _distance_to_polyline(q, qq).max() < 2e-4


def test_time_path_stretches_a_path_too_fast_for_the_limits():
    q, tau = smooth_path(seed=1)
    fast_limits = JointLimits.uf850(1.0, 1.0)
    slow = time_path(q, tau, 1.0, 0.3, fast_limits.slowed(4.0), DT)
    fast = time_path(q, tau, 1.0, 0.3, fast_limits, DT)
    assert slow[3]["stretch"] > fast[3]["stretch"]
    assert len(slow[0]) > len(fast[0])
    assert_within_limits(*slow[:3], fast_limits.slowed(4.0), DT)


def test_move_at_rest_is_a_straight_line_in_joint_space():
    q0, q1 = uf850.HOME_Q, uf850.HOME_Q + np.array([0.4, -0.2, 0.3, 1.0, -0.5, 0.8])
    q, qd, qdd = move_at_rest(q0, q1, LIMITS, DT)
    assert_within_limits(q, qd, qdd, LIMITS, DT)
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    direction = (q1 - q0) / np.linalg.norm(q1 - q0)
    offsets = (q - q0) - ((q - q0) @ direction)[:, None] * direction
    assert np.abs(offsets).max() < 1e-9  # phase synchronisation
    # Time optimal for the limiting joint: no faster than its velocity limit allows.
    assert len(q) * DT >= np.max(np.abs(q1 - q0) / LIMITS.velocity)


def test_ruckig_through_states_reaches_every_state():
    q, tau = smooth_path(n=8, seed=2)
    v = np.gradient(q, tau, axis=0) * 0.3
    v[0] = v[-1] = 0.0
    a = np.zeros_like(q)
    steps = np.full(len(q) - 1, 40)
    qq, qd, qdd, idx = ruckig_through_states(q, v, a, steps, LIMITS, DT)
    assert len(qq) == idx[-1] + 1
    assert (np.diff(idx) >= steps).all()  # never shorter than the minimum durations
    np.testing.assert_allclose(qq[idx], q, atol=1e-9)
    np.testing.assert_allclose(qd[idx], v, atol=1e-9)
    assert_within_limits(qq, qd, qdd, LIMITS, DT)


def test_verify_limits_rejects_violations():
    q, qd, qdd = move_at_rest(uf850.HOME_Q, uf850.HOME_Q + 0.5, LIMITS, DT)
    verify_limits(q, qd, qdd, LIMITS, DT)
    for mutate, needle in (
        (lambda a, b, c: b.__setitem__((10, 2), LIMITS.velocity[2] * 1.01), "velocity"),
        (lambda a, b, c: c.__setitem__((10, 1), LIMITS.acceleration[1] * 1.01), "acceleration"),
        (lambda a, b, c: a.__setitem__((5, 4), uf850.JOINT_UPPER[4] + 0.01), "upper"),
        (lambda a, b, c: b.__setitem__((-1, 0), 1e-3), "rest"),
    ):
        a, b, c = q.copy(), qd.copy(), qdd.copy()
        mutate(a, b, c)
        with pytest.raises(TimingError, match=needle):
            verify_limits(a, b, c, LIMITS, DT)


def test_concatenate_labels_and_joins_segments():
    a = move_at_rest(uf850.HOME_Q, uf850.HOME_Q + 0.1, LIMITS, DT)
    b = move_at_rest(uf850.HOME_Q + 0.1, uf850.HOME_Q, LIMITS, DT)
    tr = concatenate([("out", *a), ("back", *b)], 100.0)
    assert [s.label for s in tr.segments] == ["out", "back"]
    assert tr.segments[0].stop == tr.segments[1].start == len(a[0])
    assert len(tr) == len(a[0]) + len(b[0]) - 1
    np.testing.assert_allclose(np.diff(tr.t), DT)
    with pytest.raises(TimingError):
        concatenate([("out", *a), ("bad", *a)], 100.0)
    # Consecutive pieces with one label are one segment (a stroke cut at its corners).
    tr = concatenate([("out", *a), ("back", *b), ("back", *a)], 100.0)
    assert [(s.label, s.start) for s in tr.segments] == [("out", 0), ("back", len(a[0]))]
    assert tr.segments[-1].stop == len(tr) == len(a[0]) * 2 + len(b[0]) - 2


def test_planned_stroke_respects_timing_limits_at_every_sample():
    stroke = Stroke.load(REPO_ROOT / "scenes" / "strokes" / "example_stroke.json")
    for rate in (100.0, 250.0):
        checked = plan_stroke(stroke, config=_plan_config(rate))
        tr = checked.trajectory
        np.testing.assert_allclose(np.diff(tr.t), 1.0 / rate, atol=1e-12)
        limits = TimingConfig(rate_hz=rate).stroke_limits()
        assert_within_limits(tr.q, tr.qd, tr.qdd, limits, 1.0 / rate)
        assert [s.label for s in tr.segments] == ["approach", "descent", "stroke", "retreat"]


def _plan_config(rate):
    from hairbot.robot.plan import PlanConfig

    return PlanConfig(timing=TimingConfig(rate_hz=rate))


def test_timing_config_validation():
    TimingConfig().validate()
    for bad in (dict(rate_hz=0.5), dict(limit_scale=1.5), dict(free_space_scale=0.0), dict(ramp_s=10.0)):
        with pytest.raises(ConfigError):
            TimingConfig(**bad).validate()


def test_stroke_corners_cut_where_the_path_turns():
    from hairbot.robot.plan import stroke_corners

    line = np.linspace([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 6)
    assert stroke_corners(line, np.radians(30.0)) == [0, 5]
    # Down 3 cm, then along x: one right-angle corner at pose 3; a repeated pose is no turn.
    ell = np.array([[0, 0, 0.03], [0, 0, 0.02], [0, 0, 0.01], [0, 0, 0.0], [0.01, 0, 0], [0.01, 0, 0], [0.02, 0, 0]])
    assert stroke_corners(ell, np.radians(30.0)) == [0, 3, 6]
    # An arc turning 10 degrees a pose is cut nowhere at 30 degrees, everywhere at 5.
    a = np.radians(np.arange(0.0, 60.0, 10.0))
    arc = 0.09 * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    assert stroke_corners(arc, np.radians(30.0)) == [0, 5]
    assert stroke_corners(arc, np.radians(5.0)) == [0, 1, 2, 3, 4, 5]


def test_plan_config_validation_names_the_field():
    from hairbot.robot.plan import PlanConfig

    PlanConfig().validate()
    for field, bad in (
        ("approach_m", 0.0),
        ("approach_speed_m_s", 0.5),
        ("corner_deg", 0.0),
        ("corner_deg", 180.0),
        ("tracking_tolerance_m", float("nan")),
    ):
        with pytest.raises(ConfigError, match=f"PlanConfig.{field}"):
            PlanConfig(**{field: bad}).validate()


@pytest.mark.parametrize(
    ("length", "speed", "peak_acceleration"),
    [(0.30000000000000004, 0.92261524727156, 5.6747926299864115), (0.1, 0.2, 1.0)],
)
def test_path_profile_times_the_inputs_ruckig_raised_on_within_the_nominal_limits(length, speed, peak_acceleration):
    # The first: a stroke the planner sampled, whose profile at the degenerate acceleration limit (exactly the
    # jerk-limited ramp's peak) made Ruckig raise.
    ramp = 2.0 * speed / peak_acceleration
    s, sd, sdd = _path_profile(length, speed, ramp, 0.01)
    assert s[0] == 0.0 and s[-1] == length and sd[0] == sd[-1] == 0.0
    assert np.all(np.diff(s) >= 0)
    assert np.abs(sd).max() <= speed * (1 + 1e-9) and np.abs(sdd).max() <= peak_acceleration * (1 + 1e-9)
