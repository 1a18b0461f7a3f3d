"""Capture poses: the cap's viewpoints, and a trajectory through the ones the arm reaches that passes safety."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.perception.cameras import Intrinsics, head_to_camera, project, rigid_problem
from hairbot.perception.capture import CaptureConfig, capture_directions, plan_capture, sphere_poses

CENTRE = np.array(CaptureConfig().centre_m)


def test_directions_cover_the_cap_in_neighbour_order():
    config = CaptureConfig(views=25, elevation_deg=(-10.0, 65.0))
    d = capture_directions(config)
    assert d.shape == (25, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    el = np.degrees(np.arcsin(d[:, 2]))
    assert el.min() >= -10.0 - 1e-9 and el.max() <= 65.0 + 1e-9
    assert el[:5].mean() > el[-5:].mean()  # top ring first
    steps = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1, 1)))
    assert np.median(steps) < 60.0  # consecutive views are neighbours, not across the head


def test_sphere_poses_look_at_the_centre():
    poses = sphere_poses(CaptureConfig(views=8))
    K = Intrinsics.d405().scaled(64, 48)
    for T in poses:
        assert rigid_problem(T) is None
        uv, z = project(head_to_camera(CENTRE, T), K)
        np.testing.assert_allclose(uv, [K.cx, K.cy], atol=1e-6)
        assert z == pytest.approx(CaptureConfig().camera_radius_m)


def test_robot_capture_is_reached_timed_and_safe():
    plan = plan_capture(CaptureConfig(views=4))
    assert len(plan.q) >= 2 and len(plan.q) + len(plan.skipped) == 4
    assert plan.passed, [c.line() for c in plan.report.failures]
    traj = plan.trajectory
    K = Intrinsics.d405()
    for q, sample, T in zip(plan.q, plan.view_samples, plan.T_head_cam):
        np.testing.assert_allclose(traj.q[sample], q, atol=1e-9)
        assert np.abs(traj.qd[sample]).max() < 1e-9  # at rest while capturing
        assert rigid_problem(T) is None
        uv, z = project(head_to_camera(CENTRE, T), K)
        assert 0 < uv[0] < K.width and 0 < uv[1] < K.height and 0.2 < z < 0.5  # in view, in the D405's range
