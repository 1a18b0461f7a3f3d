"""Pinhole cameras and RGB-D views: intrinsics (the wrist D405's by default), poses, projection and the checks a
view must pass before it is used.

Frames: a camera frame is the OpenCV optical frame (+z along the optical axis, +x image right, +y image down;
the D405's `d405_optical` site in models/tool/comb.xml). `T_head_cam` maps camera coordinates to the head frame:
p_head = R p_cam + t. Pixel (i, j) (column, row) covers [i, i+1) x [j, j+1) in image coordinates (u, v), so its
centre is (i + 0.5, j + 0.5) and u = fx x / z + cx, v = fy y / z + cy.
Depth images hold the z coordinate in the camera frame, m; 0 or non-finite marks no measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairbot.errors import ConfigError
from hairbot.perception.exceptions import ViewError

D405_FOVY_DEG = 58.0
"""Vertical field of view of the wrist D405, degrees (its 87 x 58 deg datasheet FOV; camera `wrist` in
models/tool/comb.xml)."""
D405_SIZE = (1280, 720)
"""The wrist D405's capture size (width, height) px (the paper's 1280 x 720 views; comb.xml `resolution`)."""
D405_BASELINE_M = 0.018
"""Stereo baseline of the D405, m (Intel D405 datasheet); sets its depth noise (`hairbot.perception.render`)."""
RIGID_TOLERANCE = 1e-4
"""A camera pose's rotation may differ from orthonormal (|R^T R - I|, |det R - 1|) by this much."""


@dataclass(frozen=True, kw_only=True)
class Intrinsics:
    """A pinhole camera without distortion (px)."""

    width: int
    """Image width, px."""
    height: int
    """Image height, px."""
    fx: float
    """Focal length along x, px."""
    fy: float
    """Focal length along y, px."""
    cx: float
    """Principal point x, px (image coordinates: the left edge is 0)."""
    cy: float
    """Principal point y, px."""

    @classmethod
    def d405(cls, width: int = D405_SIZE[0], height: int = D405_SIZE[1]) -> "Intrinsics":
        """The wrist D405 at a capture size: square pixels, vertical FOV `D405_FOVY_DEG`, centred principal
        point (MuJoCo's model of the `wrist` camera)."""
        f = 0.5 * height / math.tan(math.radians(D405_FOVY_DEG) / 2)
        return cls(width=width, height=height, fx=f, fy=f, cx=0.5 * width, cy=0.5 * height)

    def validate(self) -> "Intrinsics":
        if not (isinstance(self.width, int) and isinstance(self.height, int) and self.width > 0 and self.height > 0):
            raise ConfigError(f"Intrinsics: expected positive int width and height, got {self.width} x {self.height}")
        values = (self.fx, self.fy, self.cx, self.cy)
        if not (all(math.isfinite(v) for v in values) and self.fx > 0 and self.fy > 0):
            raise ConfigError(f"Intrinsics: expected finite fx, fy > 0 and cx, cy, got {values}")
        return self

    @property
    def K(self) -> np.ndarray:
        """[3, 3] camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> "Intrinsics":
        """The same camera at another image size (focal lengths and principal point scale with it)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width=width, height=height, fx=self.fx * sx, fy=self.fy * sy, cx=self.cx * sx, cy=self.cy * sy
        )


def rigid_problem(T: np.ndarray) -> str | None:
    """Why a [4, 4] matrix is not a rigid transform (rotation + translation), or None when it is."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        return f"expected a [4, 4] pose, received shape {T.shape}"
    if not np.isfinite(T).all():
        return "the pose holds non-finite values"
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
        return f"the pose's last row is {T[3].tolist()}, expected [0, 0, 0, 1]"
    R = T[:3, :3]
    ortho = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if ortho > RIGID_TOLERANCE or abs(det - 1) > RIGID_TOLERANCE:
        return f"the pose's rotation is not a rotation (|R^T R - I| = {ortho:.3g}, det R = {det:.4g})"
    return None


def look_at(position_head: np.ndarray, target_head: np.ndarray, up_head=(0.0, 0.0, 1.0)) -> np.ndarray:
    """T_head_cam of a camera at `position_head` looking at `target_head`, image up toward `up_head` (m, head
    frame). -> [4, 4]."""
    p = np.asarray(position_head, dtype=np.float64)
    z = np.asarray(target_head, dtype=np.float64) - p
    z /= np.linalg.norm(z)
    up = np.asarray(up_head, dtype=np.float64)
    if abs(z @ up) > 0.999 * np.linalg.norm(up):
        up = np.array([0.0, 1.0, 0.0])  # looking straight along up: the face direction is image up
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = p
    return T


def head_to_camera(points_head: np.ndarray, T_head_cam: np.ndarray) -> np.ndarray:
    """[..., 3] head-frame points -> camera frame."""
    R, t = T_head_cam[:3, :3], T_head_cam[:3, 3]
    return (np.asarray(points_head, dtype=np.float64) - t) @ R


def project(points_cam: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points [..., 3] -> (uv [..., 2] image coordinates px, z [...] m). Points with z <= 0 get
    uv = nan."""
    p = np.asarray(points_cam, dtype=np.float64)
    z = p[..., 2]
    safe = np.where(z > 1e-9, z, np.nan)
    uv = np.stack([intrinsics.fx * p[..., 0] / safe + intrinsics.cx, intrinsics.fy * p[..., 1] / safe + intrinsics.cy])
    return np.moveaxis(uv, 0, -1), z


def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """Camera-frame ray through every pixel centre with z = 1: [H, W, 3]."""
    u = (np.arange(intrinsics.width) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) + 0.5 - intrinsics.cy) / intrinsics.fy
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv, np.ones_like(uu)], axis=-1)


@dataclass(kw_only=True)
class View:
    """One RGB-D capture with its hair mask, intrinsics and pose."""

    name: str
    """Names the view in messages (e.g. "view_07")."""
    rgb: np.ndarray
    """[H, W, 3] uint8."""
    depth: np.ndarray
    """[H, W] float32 m (camera z); 0 or non-finite where there is no measurement."""
    mask: np.ndarray
    """[H, W] bool, true on hair."""
    intrinsics: Intrinsics
    """The camera at this image size."""
    T_head_cam: np.ndarray
    """[4, 4] camera (OpenCV optical frame) to head frame."""

    def validate(self) -> "View":
        """Raise `ViewError` naming this view when it cannot be used: image, depth or mask shapes that differ
        or do not match the intrinsics, a pose that is not rigid, no hair in the mask, no valid depth on it."""
        try:
            self.intrinsics.validate()
        except ConfigError as exc:
            raise ViewError(self.name, str(exc)) from None
        size = (self.intrinsics.height, self.intrinsics.width)
        rgb, depth, mask = np.asarray(self.rgb), np.asarray(self.depth), np.asarray(self.mask)
        if rgb.ndim != 3 or rgb.shape[-1] != 3:
            raise ViewError(self.name, f"expected an RGB image [H, W, 3], received shape {rgb.shape}")
        if rgb.shape[:2] != size:
            raise ViewError(
                self.name,
                f"intrinsics are for {self.intrinsics.width} x {self.intrinsics.height} px but the image is "
                f"{rgb.shape[1]} x {rgb.shape[0]} px",
            )
        for what, array in (("depth", depth), ("mask", mask)):
            if array.shape != size:
                raise ViewError(self.name, f"{what} is {array.shape}, expected {size} like the image")
        problem = rigid_problem(self.T_head_cam)
        if problem is not None:
            raise ViewError(self.name, f"T_head_cam is not a rigid transform: {problem}")
        if not mask.any():
            raise ViewError(self.name, "no hair in the mask")
        valid = valid_depth(depth)
        if not valid.any():
            raise ViewError(self.name, "the depth image holds no valid measurement")
        if not (valid & mask).any():
            raise ViewError(self.name, "no valid depth on the hair mask")
        return self


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """[H, W] bool: finite and > 0."""
    depth = np.asarray(depth)
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0)
