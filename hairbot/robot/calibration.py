"""Hand-eye calibration of the wrist camera (eye in hand) with a ChArUco board, OpenCV `calibrateHandEye`.

    poses = capture_poses(robot, T_base_board)          # safe views of the board (IK, joint limits, clearance)
    for pose in poses: move the arm to pose.q, take an image, read T_base_flange from the arm
    result = calibrate_hand_eye(T_base_flange_list, images, K, dist)   # -> T_flange_camera, residuals

Conventions: poses are 4x4 `T_a_b` (frame b in frame a), metres. The camera frame is OpenCV's optical frame
(+z along the optical axis, +x right, +y down); the board frame is OpenCV's ChArUco object frame (origin at the
board's outer corner, x along its columns, y along its rows, so z points into the printed face), as
`solvePnP` returns it. Images are uint8 grayscale.

Capture poses (`capture_poses`): camera positions on a cap above the board (tilts from the board normal,
azimuths spread over `azimuth_span_deg` toward the arm, two distances), each looking at the board centre
with a roll about the optical axis cycling through three values against the tilts' two, so the relative
rotations between views turn about different axes (what `calibrateHandEye` needs). The flange target of
each view (through the nominal `T_flange_camera`) is solved with the robot layer's IK machinery (mink, the
same joint-limit and collision-avoidance limits as `StrokeIK`), seeded from the previous view; a view is
kept only if the IK converges, every joint keeps `joint_margin_rad` from its limits, and the arm, tool and
camera keep `min_clearance_m` from the head, its stand and the table at every configuration of the straight
joint-space move from the previous kept view (the first from `q_seed`, where the arm stands). Views are
visited in that order.

Result check: each view gives an estimate of the board in the base frame, T_base_flange T_flange_camera
T_camera_board; their spread (`HandEyeResult.board_spread_mm / _deg`) is the calibration's consistency.
`render_board_view` draws the board as a pinhole camera sees it (`warpPerspective` of the board texture), for
tests and synthetic runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairbot.assets import FLANGE_SITE
from hairbot.errors import ConfigError, HairbotError, UnreachablePose
from hairbot.robot.model import RobotModel


class CalibrationError(HairbotError):
    """Hand-eye calibration failed (too few usable views, board not found, degenerate motions)."""


@dataclass(kw_only=True)
class CharucoTarget:
    """The printed ChArUco board."""

    squares_x: int = 7
    """Squares along the board's x (columns)."""
    squares_y: int = 5
    """Squares along the board's y (rows)."""
    square_m: float = 0.03
    """Chessboard square side, m (measure the print)."""
    marker_m: float = 0.022
    """ArUco marker side, m."""
    dictionary: str = "DICT_5X5_100"
    """cv2.aruco predefined dictionary name."""

    def board(self):
        """The cv2.aruco.CharucoBoard."""
        import cv2

        if not hasattr(cv2.aruco, self.dictionary):
            raise ConfigError(f"CharucoTarget.dictionary: expected a cv2.aruco DICT_* name, got {self.dictionary!r}")
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary)

    @property
    def size_m(self) -> tuple[float, float]:
        """Board extent (x, y), m."""
        return self.squares_x * self.square_m, self.squares_y * self.square_m


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def render_board_view(
    target: CharucoTarget,
    K: np.ndarray,
    T_camera_board: np.ndarray,
    width: int,
    height: int,
    px_per_m: float = 8000,
    supersample: int = 3,
) -> np.ndarray:
    """uint8 grayscale [height, width]: the board seen by a pinhole camera (intrinsics K, no distortion) at
    T_camera_board, on a mid-grey background. The board texture (`px_per_m`) is mapped by the plane's
    homography with `warpPerspective` at `supersample` times the resolution, then area-averaged (each pixel
    integrates its footprint, as a sensor does, instead of aliasing the fine texture)."""
    import cv2

    sx, sy = target.size_m
    texture = target.board().generateImage((round(sx * px_per_m), round(sy * px_per_m)), marginSize=0, borderBits=1)
    # texture pixel (u, v) -> board point ((u + 0.5) / ppm, (v + 0.5) / ppm, 0) -> image pixel K [X Y Z]; OpenCV
    # puts pixel centres at integer coordinates both in warpPerspective and in its camera model.
    S = np.array([[1 / px_per_m, 0, 0.5 / px_per_m], [0, 1 / px_per_m, 0.5 / px_per_m], [0, 0, 1.0]])
    n = int(supersample)
    up = np.array([[n, 0, (n - 1) / 2], [0, n, (n - 1) / 2], [0, 0, 1.0]])  # image pixel -> its n x n sub-pixels
    T = np.asarray(T_camera_board, dtype=np.float64)
    H = up @ K @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]]) @ S
    size = (width * n, height * n)
    image = cv2.warpPerspective(texture, H, size, flags=cv2.INTER_LINEAR, borderValue=128)
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


def detect_board(
    image: np.ndarray, K: np.ndarray, dist: np.ndarray | None, target: CharucoTarget, min_corners: int = 8
):
    """The board's pose in the camera frame from one image -> (T_camera_board [4, 4], corners used), or None
    when fewer than `min_corners` ChArUco corners are found."""
    import cv2

    board = target.board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(image)
    if ids is None or len(ids) < min_corners:
        return None
    obj, img = board.matchImagePoints(corners, ids)
    dist = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    return _pose(cv2.Rodrigues(rvec)[0], tvec), len(ids)


@dataclass(frozen=True)
class HandEyeResult:
    """T_flange_camera [4, 4]; views used; the spread of the per-view board estimates in the base frame (max
    deviation from their mean: mm, deg); the OpenCV method."""

    T_flange_camera: np.ndarray
    views: int
    board_spread_mm: float
    board_spread_deg: float
    method: str

    def to_json(self) -> dict:
        """Plain JSON (what `hairbot execute --calibration` records in the run log)."""
        return {
            "T_flange_camera": self.T_flange_camera.tolist(),
            "views": self.views,
            "board_spread_mm": self.board_spread_mm,
            "board_spread_deg": self.board_spread_deg,
            "method": self.method,
        }


def _angle_deg(R: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def calibrate_hand_eye(
    T_base_flange: list[np.ndarray],
    images: list[np.ndarray],
    K: np.ndarray,
    dist: np.ndarray | None = None,
    target: CharucoTarget | None = None,
    method: str = "PARK",
) -> HandEyeResult:
    """Eye-in-hand calibration from views (flange pose from the arm, image from the wrist camera) -> result.
    Views where the board is not found are skipped; fewer than 3 usable views raise CalibrationError."""
    import cv2

    target = target or CharucoTarget()
    name = f"CALIB_HAND_EYE_{method.upper()}"
    if not hasattr(cv2, name):
        raise ConfigError(
            f"calibrate_hand_eye: expected method TSAI | PARK | HORAUD | ANDREFF | DANIILIDIS, got {method!r}"
        )
    if len(T_base_flange) != len(images):
        raise ConfigError(f"calibrate_hand_eye: {len(T_base_flange)} flange poses for {len(images)} images")
    flanges, boards = [], []
    for T_bf, image in zip(T_base_flange, images):
        found = detect_board(image, K, dist, target)
        if found is not None:
            flanges.append(np.asarray(T_bf, dtype=np.float64))
            boards.append(found[0])
    if len(boards) < 3:
        raise CalibrationError(
            f"hand-eye: the board was found in {len(boards)} of {len(images)} views; expected at least 3 (check the "
            "board is in view and lit, and the target's dictionary and sizes)"
        )
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in flanges], [T[:3, 3] for T in flanges],
        [T[:3, :3] for T in boards], [T[:3, 3] for T in boards], method=getattr(cv2, name),
    )  # fmt: skip
    T_fc = _pose(R, t)
    estimates = np.array([T_bf @ T_fc @ T_cb for T_bf, T_cb in zip(flanges, boards)])  # [V, 4, 4] T_base_board
    mean_t = estimates[:, :3, 3].mean(axis=0)
    U, _, Vt = np.linalg.svd(estimates[:, :3, :3].sum(axis=0))
    mean_R = U @ Vt
    spread_mm = float(np.linalg.norm(estimates[:, :3, 3] - mean_t, axis=1).max() * 1000)
    spread_deg = max(_angle_deg(mean_R.T @ E[:3, :3]) for E in estimates)
    return HandEyeResult(T_fc, len(boards), spread_mm, spread_deg, method.upper())


# -- capture poses -----------------------------------------------------------------------------------------------
@dataclass(kw_only=True)
class CaptureConfig:
    """Where the capture routine puts the camera."""

    views: int = 10
    """Views to produce."""
    tilts_deg: tuple[float, ...] = (20.0, 35.0)
    """Angles between the line of sight and the board normal, deg (alternated)."""
    distances_m: tuple[float, ...] = (0.26, 0.32)
    """Camera-to-board-centre distances, m (alternated)."""
    azimuth_span_deg: float = 140.0
    """The views' azimuths spread over this span, centred on the direction from the board to the arm base."""
    roll_deg: float = 25.0
    """Roll about the optical axis, cycling -, 0, + (against the tilts' two-cycle: diverse rotations), deg."""
    min_clearance_m: float = 0.03
    """The arm, tool and camera keep this far from the head, its stand and the table (poses and moves)."""
    joint_margin_rad: float = 0.05
    """Every joint keeps this far from its limits."""
    position_tolerance_m: float = 0.001
    """IK convergence: flange position error, m."""
    angle_tolerance_deg: float = 0.5
    """IK convergence: flange orientation error, deg."""

    def validate(self) -> None:
        """Raise ConfigError unless every setting is in its range."""
        if not (3 <= self.views <= 50):
            raise ConfigError(f"CaptureConfig.views: expected 3..50, got {self.views}")
        if not self.tilts_deg or not all(0 <= a < 70 for a in self.tilts_deg):
            raise ConfigError(f"CaptureConfig.tilts_deg: expected angles in [0, 70) deg, got {self.tilts_deg}")
        if not self.distances_m or not all(0.1 <= d <= 0.8 for d in self.distances_m):
            raise ConfigError(f"CaptureConfig.distances_m: expected in [0.1, 0.8] m, got {self.distances_m}")
        if not (0 < self.azimuth_span_deg <= 360):
            raise ConfigError(f"CaptureConfig.azimuth_span_deg: expected in (0, 360], got {self.azimuth_span_deg}")


@dataclass(frozen=True)
class CapturePose:
    """One view: joint angles q [6] rad, and the camera pose it gives with the nominal mount (base frame)."""

    q: np.ndarray
    T_base_camera: np.ndarray


def nominal_T_flange_camera(robot: RobotModel) -> np.ndarray:
    """The wrist camera's optical frame in the flange frame, as the tool model places it (the mount's CAD)."""
    q = robot.home_q
    return np.linalg.inv(robot.site_pose_world(q, robot.flange_site)) @ robot.site_pose_world(q, "d405_optical")


def _look_at(position: np.ndarray, target: np.ndarray, roll_rad: float) -> np.ndarray:
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    return _pose(np.stack([x, y, z], axis=1), position)


def capture_poses(
    robot: RobotModel,
    T_base_board: np.ndarray,
    target: CharucoTarget | None = None,
    config: CaptureConfig | None = None,
    T_flange_camera: np.ndarray | None = None,
    q_seed: np.ndarray | None = None,
) -> list[CapturePose]:
    """Safe views of the board (see the module docstring) -> CapturePoses in visiting order. Raises
    CalibrationError when fewer than 3 views pass."""
    import mink

    from hairbot.robot.ik import StrokeIK

    config = config or CaptureConfig()
    config.validate()
    target = target or CharucoTarget()
    T_fc = nominal_T_flange_camera(robot) if T_flange_camera is None else np.asarray(T_flange_camera, float)
    T_cf = np.linalg.inv(T_fc)
    T_board = np.asarray(T_base_board, dtype=np.float64)
    sx, sy = target.size_m
    centre = (T_board @ np.array([sx / 2, sy / 2, 0.0, 1.0]))[:3]
    normal = T_board[:3, 2] * (1.0 if T_board[2, 2] >= 0 else -1.0)  # the side the camera looks from (up)
    toward_base = -centre[:2] / max(np.linalg.norm(centre[:2]), 1e-9)
    az0 = math.atan2(toward_base[1], toward_base[0])
    ik = StrokeIK(robot)
    task = mink.FrameTask(FLANGE_SITE, "site", position_cost=1.0, orientation_cost=0.3)
    T_world_base = robot.T_world_base
    q = robot.home_q.copy() if q_seed is None else np.asarray(q_seed, dtype=np.float64).copy()
    lo, hi = robot.q_lower + config.joint_margin_rad, robot.q_upper - config.joint_margin_rad
    poses: list[CapturePose] = []
    for i in range(config.views):
        frac = i / max(config.views - 1, 1)
        az = az0 + math.radians(config.azimuth_span_deg) * (frac - 0.5)
        tilt = math.radians(config.tilts_deg[i % len(config.tilts_deg)])
        dist = config.distances_m[(i // len(config.tilts_deg)) % len(config.distances_m)]
        horizontal = np.array([math.cos(az), math.sin(az), 0.0])
        direction = math.cos(tilt) * normal + math.sin(tilt) * horizontal
        roll = math.radians(config.roll_deg) * ((i % 3) - 1)  # -, 0, + (the tilts alternate in twos)
        T_base_camera = _look_at(centre + dist * direction, centre, roll)
        goal = T_world_base @ T_base_camera @ T_cf  # flange target, world frame
        try:
            q_view = _solve_pose(ik, task, goal, q, config)
        except UnreachablePose:
            continue
        if (q_view < lo).any() or (q_view > hi).any() or not _clear_path(ik, q, q_view, config.min_clearance_m):
            continue
        poses.append(CapturePose(q_view, T_base_camera))
        q = q_view
    if len(poses) < 3:
        raise CalibrationError(
            f"capture_poses: {len(poses)} of {config.views} views are reachable and clear; expected at least 3 "
            "(move the board closer to the arm, or widen the tilts and distances)"
        )
    return poses


def _solve_pose(ik, task, goal: np.ndarray, q_seed: np.ndarray, config: CaptureConfig) -> np.ndarray:
    """Full flange pose IK (mink, with StrokeIK's joint and collision limits) from q_seed -> q [6] rad."""
    import mink

    ik._set_q(q_seed)
    task.set_target(mink.SE3.from_matrix(goal))
    limits = [ik.configuration_limit, ik.collision_limit]
    site = ik.robot.flange_site
    for _ in range(400):
        v = mink.solve_ik(ik.configuration, [task, ik.damping_task], 0.05, ik.config.solver, damping=1e-3,
                          limits=limits)  # fmt: skip
        ik.configuration.integrate_inplace(v, 0.05)
        d = ik.configuration.data
        p_err = float(np.linalg.norm(d.site_xpos[site] - goal[:3, 3]))
        R = d.site_xmat[site].reshape(3, 3)
        if p_err < config.position_tolerance_m and _angle_deg(R.T @ goal[:3, :3]) < config.angle_tolerance_deg:
            return ik._q()
    raise UnreachablePose(0, p_err, "calibration view: the flange pose did not converge")


def _clear_path(ik, q0: np.ndarray, q1: np.ndarray, clearance: float, steps: int = 12) -> bool:
    """Every configuration on the straight joint move q0 -> q1 (steps + 1 samples) keeps `clearance` between
    the IK's robot geoms plus the comb shaft and the head, its stand and the table."""
    import mujoco

    model, data = ik.robot.model, ik.configuration.data
    robot_geoms = list(ik.robot_geoms) + [model.geom("comb_shaft").id]
    fromto = np.empty(6)
    for s in np.linspace(0.0, 1.0, steps + 1):
        ik._set_q(q0 + s * (q1 - q0))
        for g1 in robot_geoms:
            for g2 in ik.env_geoms:
                if mujoco.mj_geomDistance(model, data, g1, g2, clearance, fromto) < clearance:
                    return False
    return True
