"""Hand-eye calibration on rendered ChArUco views with a known camera mount: capture poses from the robot layer's
IK that are safe, and the mount recovered to under 1 mm / 0.5 deg."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hairbot.robot import uf850_constants as uf850
from hairbot.robot.calibration import (
    CalibrationError,
    CaptureConfig,
    CharucoTarget,
    calibrate_hand_eye,
    capture_poses,
    detect_board,
    nominal_T_flange_camera,
    render_board_view,
)
from hairbot.robot.model import default_robot

K = np.array([[640.0, 0.0, 319.5], [0.0, 640.0, 239.5], [0.0, 0.0, 1.0]])
"""A 640 x 480 pinhole camera (about the D405's 87 deg horizontal field of view at 848 px, cropped)."""
Q_OVER_BOARD = np.array([-1.2, -0.3, -0.5, 0.0, 0.8, -1.2])
"""A configuration above the board, clear of the head (where the operator parks the arm before capturing)."""


def board_on_table() -> np.ndarray:
    """T_base_board: face up on the table, 35 cm to the arm's right of the head, its origin at a corner."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # the ChArUco frame's z points into the board: down
    T[:3, 3] = [0.12, -0.22, 0.002]
    return T


def rotation(rx, ry, rz) -> np.ndarray:
    """Rz Ry Rx of angles in degrees."""
    a, b, c = np.radians([rx, ry, rz])
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    Rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@pytest.fixture(scope="module")
def poses():
    return capture_poses(default_robot(), board_on_table(), q_seed=Q_OVER_BOARD)


def test_capture_poses_are_reachable_inside_the_limits_and_clear(poses):
    robot = default_robot()
    assert len(poses) >= 6
    margin = CaptureConfig().joint_margin_rad
    T_fc = nominal_T_flange_camera(robot)
    target = CharucoTarget()
    centre = (board_on_table() @ np.array([*np.array(target.size_m) / 2, 0.0, 1.0]))[:3]
    axes = []
    for pose in poses:
        assert (pose.q >= uf850.JOINT_LOWER + margin - 1e-9).all() and (
            pose.q <= uf850.JOINT_UPPER - margin + 1e-9
        ).all()
        T_bc = uf850.dh_flange_pose(pose.q) @ T_fc  # where the camera really is at q (FK of the solution)
        np.testing.assert_allclose(T_bc[:3, 3], pose.T_base_camera[:3, 3], atol=2e-3)  # the IK reached the view
        sight = (centre - T_bc[:3, 3]) / np.linalg.norm(centre - T_bc[:3, 3])
        assert sight @ T_bc[:3, 2] > math.cos(math.radians(1.0))  # looking at the board centre
        axes.append(T_bc[:3, :3])
    # Relative rotations turn about axes at least 20 deg apart (calibrateHandEye needs two non-parallel ones).
    rotvecs = []
    for a, b in zip(axes, axes[1:]):
        R = a.T @ b
        w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        rotvecs.append(w / np.linalg.norm(w))
    cos = np.abs(np.array(rotvecs) @ np.array(rotvecs).T)  # as lines: the sign of an axis does not matter
    assert cos.min() < math.cos(math.radians(20.0))


def test_hand_eye_recovers_a_known_mount(poses):
    robot = default_robot()
    T_true = nominal_T_flange_camera(robot)
    offset = np.eye(4)
    offset[:3, :3] = rotation(1.5, -2.0, 1.0)  # the bracket as built differs from the CAD by mm and degrees
    offset[:3, 3] = [0.003, -0.002, 0.004]
    T_true = T_true @ offset
    target = CharucoTarget()
    rng = np.random.default_rng(0)
    flanges, images = [], []
    for pose in poses:
        T_base_flange = uf850.dh_flange_pose(pose.q)
        T_camera_board = np.linalg.inv(T_true) @ np.linalg.inv(T_base_flange) @ board_on_table()
        image = render_board_view(target, K, T_camera_board, 640, 480).astype(float)
        images.append(np.clip(image + rng.normal(0.0, 2.0, image.shape), 0, 255).astype(np.uint8))  # sensor noise
        flanges.append(T_base_flange)
    images.append(np.full((480, 640), 128, np.uint8))  # a view where the board is not visible: skipped
    flanges.append(flanges[-1])
    result = calibrate_hand_eye(flanges, images, K, target=target)
    assert result.views == len(poses)
    error = np.linalg.inv(T_true) @ result.T_flange_camera
    angle = math.degrees(math.acos(np.clip((np.trace(error[:3, :3]) - 1) / 2, -1, 1)))
    assert np.linalg.norm(error[:3, 3]) < 1e-3 and angle < 0.5, (np.linalg.norm(error[:3, 3]), angle)
    print(f"hand-eye error {np.linalg.norm(error[:3, 3]) * 1000:.3f} mm, {angle:.3f} deg, {result.views} views")
    assert result.board_spread_mm < 2.0 and result.board_spread_deg < 0.5
    assert set(result.to_json()) >= {"T_flange_camera", "views", "board_spread_mm"}


def test_board_detection_and_failures():
    target = CharucoTarget()
    T = np.eye(4)
    T[:3, 3] = [-0.1, -0.07, 0.3]  # 30 cm in front, the board centred
    found = detect_board(render_board_view(target, K, T, 640, 480), K, None, target)
    assert found is not None and found[1] == (target.squares_x - 1) * (target.squares_y - 1)
    np.testing.assert_allclose(found[0], T, atol=2e-4)
    with pytest.raises(CalibrationError, match="found in 0 of 3 views"):
        calibrate_hand_eye([np.eye(4)] * 3, [np.zeros((480, 640), np.uint8)] * 3, K)
    far = board_on_table()
    far[:3, 3] = [1.5, -1.5, 0.0]  # beyond the arm's reach
    with pytest.raises(CalibrationError, match="reachable and clear"):
        capture_poses(default_robot(), far, config=CaptureConfig(views=3), q_seed=Q_OVER_BOARD)
