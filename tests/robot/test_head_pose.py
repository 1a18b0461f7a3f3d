"""Head registration on ray-cast depth with a known head pose (< 2 mm / 1 deg, from the coarse global start and
from an expected pose), its failures, and the between-strokes monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hairbot.head import default_head
from hairbot.robot.head_pose import (
    HeadMonitor,
    HeadRegistrationConfig,
    RegistrationError,
    depth_to_points,
    pose_error,
    register_head,
    render_head_depth,
)

K = np.array([[200.0, 0.0, 99.5], [0.0, 200.0, 74.5], [0.0, 0.0, 1.0]])
"""A 200 x 150 depth camera (coarse, to keep the test fast; the D405 gives 848 x 480)."""


def pose(yaw_deg: float, pitch_deg: float, roll_deg: float, position) -> np.ndarray:
    a, b, c = np.radians([roll_deg, pitch_deg, yaw_deg])
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    Rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rz @ Ry @ Rx, position
    return T


def look_at(position, target) -> np.ndarray:
    """T_base_camera (OpenCV optical frame) at `position` looking at `target`, image x horizontal."""
    z = np.asarray(target, float) - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.stack([x, np.cross(z, x), z], axis=1), position
    return T


def observe(T_base_head, camera_in_head, seed=0):
    """Depth points (camera frame) of the head seen from `camera_in_head` (head frame), 0.5 mm noise."""
    head = default_head()
    position = (T_base_head @ np.array([*camera_in_head, 1.0]))[:3]
    T_base_camera = look_at(position, (T_base_head @ np.array([0.0, 0.0, 0.05, 1.0]))[:3])
    depth = render_head_depth(head, np.linalg.inv(T_base_camera) @ T_base_head, K, 200, 150)
    points = depth_to_points(depth, K)
    points += np.random.default_rng(seed).normal(0.0, 0.0005, points.shape)
    return points, T_base_camera


# A seated person: the head a little turned and tilted, 45 cm in front of the arm (the scene's layout).
T_TRUE = pose(12.0, 6.0, -8.0, [0.46, 0.02, 0.31])


@pytest.mark.parametrize("camera_in_head", [(0.15, 0.30, 0.20), (0.0, -0.25, 0.30)], ids=["face", "back"])
def test_registration_from_the_global_start(camera_in_head):
    points, T_base_camera = observe(T_TRUE, camera_in_head)
    result = register_head(points, default_head(), T_base_camera)
    shift, angle = pose_error(result.T_base_head, T_TRUE)
    assert shift < 0.002 and angle < 1.0, (shift, angle, result.start)
    assert result.start.startswith("global") and result.fitness > 0.95 and result.rmse_m < 0.0015
    np.testing.assert_allclose(T_base_camera @ result.T_camera_head, result.T_base_head, atol=1e-9)


def test_registration_from_an_expected_pose_and_the_monitor():
    head = default_head()
    T_moved = T_TRUE @ pose(4.0, 0.0, 0.0, [0.01, -0.005, 0.0])  # the person turned 4 deg and shifted 1 cm
    points, T_base_camera = observe(T_moved, (0.3, 0.15, 0.1), seed=1)
    result = register_head(points, head, T_base_camera, T_base_head_expected=T_TRUE)
    shift, angle = pose_error(result.T_base_head, T_moved)
    assert shift < 0.002 and angle < 1.0, (shift, angle, result.start)

    monitor = HeadMonitor(lambda: result.T_base_head, T_TRUE, head, max_shift_m=0.005, max_angle_deg=3.0)
    motion = monitor.check()
    assert motion.moved and motion.shift_m > 0.01 and 3.0 < motion.angle_deg < 5.0
    assert "head moved" in motion.reason and "since planning" in motion.reason
    still = monitor.compare(T_TRUE @ pose(0.3, 0.0, 0.0, [0.001, 0.0, 0.0]))
    assert not still.moved and still.shift_m < 0.005


def test_registration_failures_are_one_line():
    head = default_head()
    with pytest.raises(RegistrationError, match="depth points after down-sampling"):
        register_head(np.random.default_rng(0).normal(size=(50, 3)) * 0.01, head, np.eye(4))
    wall = np.stack(np.meshgrid(np.linspace(-0.2, 0.2, 40), np.linspace(-0.2, 0.2, 40)), -1).reshape(-1, 2)
    wall = np.column_stack([wall, np.full(len(wall), 0.5)])  # a flat wall 50 cm in front: not a head
    with pytest.raises(RegistrationError, match="best fit matches") as info:
        register_head(wall, head, np.eye(4), config=HeadRegistrationConfig(yaw_steps=2))
    assert "\n" not in str(info.value)
