"""The camera layer: perception views as frusta (line segments, head frame, m). A view is a pose T_head_cam
[4, 4] (OpenCV axes: z forward, y down) and pinhole intrinsics; its frustum is the pyramid from the camera
centre to the image corners at `depth_m`, with a small triangle over the image's top edge marking "up".
`capture_frusta` draws the default multi-view capture (`hairbot.perception.capture.sphere_poses`, the D405)."""

from __future__ import annotations

import numpy as np

from hairbot.errors import ConfigError
from hairbot.perception.cameras import Intrinsics
from hairbot.viewer.payloads import Segments

FRUSTUM_COLOR = (60, 60, 220)
"""Frustum edges."""
FRUSTUM_DEPTH_M = 0.05
"""Distance from the camera centre to the drawn image plane, m."""


def frustum_segments(
    T_head_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_m: float = FRUSTUM_DEPTH_M,
    color: tuple[int, int, int] = FRUSTUM_COLOR,
) -> Segments:
    """Frusta of poses [V, 4, 4] (or one [4, 4]) -> 11 segments per view: 4 from the centre to the corners,
    4 around the image, 3 of the "up" triangle."""
    T = np.asarray(T_head_cam, dtype=np.float64).reshape(-1, 4, 4)
    if not np.isfinite(T).all():
        raise ConfigError("frustum_segments: camera poses hold non-finite values")
    w, h = intrinsics.width, intrinsics.height
    pixels = np.array([[0, 0], [w, 0], [w, h], [0, h], [0.3 * w, 0], [0.7 * w, 0], [0.5 * w, -0.2 * h]], float)
    rays = np.stack([(pixels[:, 0] - intrinsics.cx) / intrinsics.fx, (pixels[:, 1] - intrinsics.cy) / intrinsics.fy])
    cam = np.concatenate([depth_m * np.vstack([rays, np.ones(len(pixels))]).T, np.zeros((1, 3))])  # [8, 3]
    edges = [(7, 0), (7, 1), (7, 2), (7, 3), (0, 1), (1, 2), (2, 3), (3, 0), (4, 6), (6, 5), (5, 4)]
    head = np.einsum("vij,pj->vpi", T[:, :3, :3], cam) + T[:, None, :3, 3]  # [V, 8, 3]
    points = np.stack([head[:, [a for a, _ in edges]], head[:, [b for _, b in edges]]], axis=2)  # [V, 11, 2, 3]
    return Segments(points.reshape(-1, 2, 3), np.array(color, np.uint8))


def capture_frusta(depth_m: float = FRUSTUM_DEPTH_M) -> Segments:
    """The default capture's viewpoints (`CaptureConfig()` on its spherical cap) with the D405's intrinsics."""
    from hairbot.perception.capture import sphere_poses

    return frustum_segments(sphere_poses(), Intrinsics.d405(), depth_m)
