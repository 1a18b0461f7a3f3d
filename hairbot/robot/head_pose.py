"""The head's pose in the robot frame: register the head model to wrist-camera depth, and watch it move.

The paper assumes a fixed head; a person's head moves. Before each stroke the head is registered again and the
executor compares it with the pose the stroke was planned for (`HeadMonitor`).

Registration (`register_head`), with open3d:
1. Points: the depth image back-projected (`depth_to_points`, pinhole intrinsics K, depth in m along +z), in the
   camera frame (OpenCV: +z optical axis, +x right, +y down), moved to the base frame by T_base_camera (the
   arm's forward kinematics and the hand-eye calibration), voxel-downsampled.
2. Coarse global start: a person sits upright, so the head's z is near the base's z. The head centre is put
   `centre_depth_m` behind the observed points' centroid along the line of sight, and `yaw_steps` yaws
   (times the `tilts_deg` pitches and rolls) are each refined by a short coarse ICP; the best
   `global_candidates` go on, with the expected pose when given (the last registration, or the layout). A
   head is nearly round about its vertical axis, and a feature-matching start (FPFH + RANSAC, tried first)
   kept landing on the back of the head fitted to the face (80 % inliers against 99 %), nondeterministically;
   the yaw sweep is deterministic and finds the face.
3. Fine: point-to-plane ICP of the observed points onto the model (every observed point has a model
   counterpart; the model's far side does not pull), coarse to fine correspondence distances.
4. The refined start with the most inliers (then the lowest RMS) wins. -> `HeadRegistration` with
   T_base_head, T_camera_head, fitness (inlier fraction) and inlier RMS (m).

`render_head_depth` renders the head mesh's depth from a pinhole camera by ray casting (open3d), for tests and
synthetic runs. Poses are 4x4 homogeneous transforms `T_a_b` (frame b in frame a); metres and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hairbot.errors import ConfigError, HairbotError
from hairbot.head import HeadModel


class RegistrationError(HairbotError):
    """The head model could not be registered to the depth points (too few points, or no good fit)."""


@dataclass(kw_only=True)
class HeadRegistrationConfig:
    """Settings of the head registration."""

    voxel_m: float = 0.008
    """Voxel size of the down-sampled clouds used for features and RANSAC, m."""
    fine_voxel_m: float = 0.002
    """Voxel size of the clouds ICP refines on, m."""
    model_points: int = 30000
    """Points sampled on the head mesh for the model cloud."""
    yaw_steps: int = 12
    """Global start: head yaws tried about the base's vertical axis (evenly spaced over a turn)."""
    tilts_deg: tuple[float, ...] = (0.0,)
    """Global start: pitches and rolls tried (each combination, for each yaw), deg."""
    centre_depth_m: float = 0.06
    """Global start: the head centre is put this far behind the observed points' centroid, m."""
    global_candidates: int = 2
    """The best this many global starts (after a coarse ICP) are refined."""
    icp_distances_m: tuple[float, ...] = (0.02, 0.008, 0.003)
    """ICP correspondence distances, coarse to fine, m."""
    min_points: int = 500
    """Fewer observed points than this (after down-sampling to fine_voxel_m): refuse."""
    min_fitness: float = 0.9
    """The winning fit must match at least this fraction of the observed points (within the finest distance)."""

    def validate(self) -> None:
        """Raise ConfigError unless every setting is in its range."""
        if not (0.0005 <= self.fine_voxel_m <= self.voxel_m <= 0.05):
            raise ConfigError(
                "HeadRegistrationConfig: expected 0.0005 <= fine_voxel_m <= voxel_m <= 0.05 m, got "
                f"{self.fine_voxel_m}, {self.voxel_m}"
            )
        if not (1000 <= self.model_points <= 10**6):
            raise ConfigError(f"HeadRegistrationConfig.model_points: expected 1e3..1e6, got {self.model_points}")
        if not self.icp_distances_m or min(self.icp_distances_m) <= 0:
            raise ConfigError(
                f"HeadRegistrationConfig.icp_distances_m: expected positive m, got {self.icp_distances_m}"
            )
        if not (0 < self.min_fitness <= 1):
            raise ConfigError(f"HeadRegistrationConfig.min_fitness: expected in (0, 1], got {self.min_fitness}")


@dataclass(frozen=True)
class HeadRegistration:
    """A registration result: T_base_head and T_camera_head [4, 4], fitness (inlier fraction), rmse_m, and
    which start won."""

    T_base_head: np.ndarray
    T_camera_head: np.ndarray
    fitness: float
    rmse_m: float
    start: str  # "expected" or "global (yaw N deg)"


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation angle (deg) between two poses."""
    dT = np.linalg.inv(T_a) @ T_b
    cos = np.clip((np.trace(dT[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), math.degrees(math.acos(cos))


def depth_to_points(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Back-project a depth image [H, W] (m along +z; 0, NaN or inf: no return) -> points [N, 3], camera frame."""
    depth = np.asarray(depth, dtype=np.float64)
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u]
    x = (u + 0.5 - K[0, 2]) * z / K[0, 0]  # pixel centres: pixel (0, 0) covers [0, 1) x [0, 1)
    y = (v + 0.5 - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1)


def _mesh(head: HeadModel):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(head.vertices.astype(np.float64)),
        o3d.utility.Vector3iVector(head.faces.astype(np.int32)),
    )
    mesh.compute_vertex_normals()
    return mesh


def render_head_depth(head: HeadModel, T_camera_head: np.ndarray, K: np.ndarray, width: int, height: int) -> np.ndarray:
    """Depth image [height, width] float32 m (along +z; inf where no surface) of the head mesh seen by a pinhole
    camera with intrinsics K [3, 3] at T_camera_head (OpenCV optical frame), by ray casting pixel centres."""
    import open3d as o3d

    mesh = _mesh(head)
    mesh.transform(np.asarray(T_camera_head, dtype=np.float64))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    dirs = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)  # z = 1
    rays = np.concatenate([np.zeros_like(dirs), dirs], axis=-1).astype(np.float32)
    t_hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()  # along dirs with |dirs.z| = 1: depth
    return t_hit.astype(np.float32)


def _cloud(points: np.ndarray, voxel: float):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    cloud = cloud.voxel_down_sample(voxel)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    return cloud


def _yaw(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _tilt(pitch: float, roll: float) -> np.ndarray:
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    ry = np.array([[cr, 0.0, sr], [0.0, 1.0, 0.0], [-sr, 0.0, cr]])
    return ry @ rx


def register_head(
    points_camera: np.ndarray,
    head: HeadModel,
    T_base_camera: np.ndarray,
    T_base_head_expected: np.ndarray | None = None,
    config: HeadRegistrationConfig | None = None,
) -> HeadRegistration:
    """Register the head model to observed points [N, 3] (camera frame; the camera at T_base_camera) ->
    HeadRegistration (see the module docstring). Raises RegistrationError when there are too few points or no
    start reaches `min_fitness`."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    config = config or HeadRegistrationConfig()
    config.validate()
    points_camera = np.asarray(points_camera, dtype=np.float64)
    if points_camera.ndim != 2 or points_camera.shape[1] != 3 or not np.isfinite(points_camera).all():
        raise RegistrationError(f"register_head: expected finite points [N, 3], got shape {points_camera.shape}")
    T_base_camera = np.asarray(T_base_camera, dtype=np.float64)
    points = points_camera @ T_base_camera[:3, :3].T + T_base_camera[:3, 3]  # [N, 3] base frame
    fine = _cloud(points, config.fine_voxel_m)
    if len(fine.points) < config.min_points:
        raise RegistrationError(
            f"register_head: {len(fine.points)} depth points after down-sampling, expected >= {config.min_points}: "
            "is the head in the camera's view and range?"
        )
    coarse = _cloud(points, config.voxel_m)
    model = _mesh(head).sample_points_uniformly(config.model_points, use_triangle_normal=True)
    model_fine = model.voxel_down_sample(config.fine_voxel_m)  # keeps the mesh's triangle normals
    model_coarse = model.voxel_down_sample(config.voxel_m)

    # Starts, as T_head_base (observed points -> model). The coarse global start: the head upright (its z along
    # the base's z, within the tilts), its centre behind the observed surface along the line of sight.
    starts: list[tuple[str, np.ndarray]] = []
    if T_base_head_expected is not None:
        starts.append(("expected", np.linalg.inv(np.asarray(T_base_head_expected, dtype=np.float64))))
    centroid = points.mean(axis=0)
    sight = centroid - T_base_camera[:3, 3]
    centre = centroid + config.centre_depth_m * sight / np.linalg.norm(sight)
    grid = []
    for yaw in np.arange(config.yaw_steps) * (2 * math.pi / config.yaw_steps):
        for pitch in np.radians(config.tilts_deg):
            for roll in np.radians(config.tilts_deg):
                T = np.eye(4)
                T[:3, :3] = _yaw(yaw) @ _tilt(pitch, roll)
                T[:3, 3] = centre
                T = reg.registration_icp(
                    coarse,
                    model_coarse,
                    config.icp_distances_m[0],
                    np.linalg.inv(T),
                    reg.TransformationEstimationPointToPlane(),
                    reg.ICPConvergenceCriteria(max_iteration=15),
                )
                grid.append((T.fitness, -T.inlier_rmse, np.asarray(T.transformation), yaw))
    grid.sort(key=lambda g: (round(g[0], 2), g[1]), reverse=True)
    for _, _, T, yaw in grid[: config.global_candidates]:
        starts.append((f"global (yaw {math.degrees(yaw):.0f} deg)", T))

    best = None
    for label, T in starts:
        for distance in config.icp_distances_m:
            T = reg.registration_icp(
                fine, model_fine, distance, T, reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(max_iteration=30),
            ).transformation  # fmt: skip
        final = reg.evaluate_registration(fine, model_fine, config.icp_distances_m[-1], T)
        key = (round(final.fitness, 3), -final.inlier_rmse)
        if best is None or key > best[0]:
            best = (key, label, np.asarray(T), final)
    (_, label, T_head_base, final) = best
    if final.fitness < config.min_fitness:
        raise RegistrationError(
            f"register_head: best fit matches {final.fitness:.0%} of the depth points (expected >= "
            f"{config.min_fitness:.0%}): the view may show too little of the head, or something else"
        )
    T_base_head = np.linalg.inv(T_head_base)
    return HeadRegistration(
        T_base_head=T_base_head,
        T_camera_head=np.linalg.inv(T_base_camera) @ T_base_head,
        fitness=float(final.fitness),
        rmse_m=float(final.inlier_rmse),
        start=label,
    )


# -- between strokes -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HeadMotion:
    """How far the head moved from the planned pose: largest displacement of its bounding-box corners (m) and
    rotation (deg), against the limits; T_base_head [4, 4] is the newly measured pose."""

    moved: bool
    shift_m: float
    angle_deg: float
    limit_m: float
    limit_deg: float
    T_base_head: np.ndarray

    @property
    def reason(self) -> str:
        """One line: how far the head moved, against the limits."""
        verdict = "moved" if self.moved else "still"
        return (
            f"head {verdict}: {self.shift_m * 1000:.1f} mm / {self.angle_deg:.1f} deg since planning (limits "
            f"{self.limit_m * 1000:g} mm / {self.limit_deg:g} deg)"
        )


class HeadMonitor:
    """Re-measures the head pose (`measure() -> T_base_head [4, 4]`, e.g. a capture plus `register_head`) and
    compares it with the pose the strokes were planned for.

    The shift is the largest displacement of the head model's bounding-box corners, so a rotation about the
    neck counts by how far it moves the scalp."""

    def __init__(
        self,
        measure: Callable[[], np.ndarray],
        T_base_head_planned: np.ndarray,
        head: HeadModel,
        max_shift_m: float = 0.005,
        max_angle_deg: float = 3.0,
    ):
        if not (0 < max_shift_m <= 0.1) or not (0 < max_angle_deg <= 45):
            raise ConfigError(
                f"HeadMonitor: expected max_shift_m in (0, 0.1] and max_angle_deg in (0, 45], got {max_shift_m}, "
                f"{max_angle_deg}"
            )
        self.measure = measure
        self.T_base_head_planned = np.asarray(T_base_head_planned, dtype=np.float64)
        self.max_shift_m = max_shift_m
        self.max_angle_deg = max_angle_deg
        lo, hi = head.bounds
        self._corners = np.array(
            [[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )

    def compare(self, T_base_head: np.ndarray) -> HeadMotion:
        """The motion from the planned pose to T_base_head."""
        T_base_head = np.asarray(T_base_head, dtype=np.float64)
        shift = float(
            np.linalg.norm(
                (T_base_head @ self._corners.T - self.T_base_head_planned @ self._corners.T)[:3], axis=0
            ).max()
        )
        _, angle = pose_error(self.T_base_head_planned, T_base_head)
        moved = shift > self.max_shift_m or angle > self.max_angle_deg
        return HeadMotion(moved, shift, angle, self.max_shift_m, self.max_angle_deg, T_base_head)

    def check(self) -> HeadMotion:
        """Measure the head now and compare."""
        return self.compare(self.measure())
