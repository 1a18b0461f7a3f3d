"""Pose conversions between 4x4 homogeneous transforms and Warp transforms (position m, quaternion xyzw)."""

from __future__ import annotations

import numpy as np


def pose7(T: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transforms [W, 4, 4] -> Warp transforms [W, 7] (position, quaternion xyzw)."""
    R = T[:, :3, :3]
    q = np.empty((len(T), 4))
    for n, r in enumerate(R):  # Shepperd: divide by the largest component, robust at 180 degrees
        tr = np.trace(r)
        k = int(np.argmax([tr, r[0, 0], r[1, 1], r[2, 2]]))
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + tr)
            q[n] = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
        elif k == 1:
            s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            q[n] = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        elif k == 2:
            s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            q[n] = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            q[n] = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([T[:, :3, 3], q], axis=1)


def matrix(pose7: np.ndarray) -> np.ndarray:
    """Warp transforms [W, 7] -> 4x4 homogeneous transforms [W, 4, 4]."""
    x, y, z, w = pose7[:, 3], pose7[:, 4], pose7[:, 5], pose7[:, 6]
    T = np.tile(np.eye(4), (len(pose7), 1, 1))
    T[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    T[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    T[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    T[:, :3, 3] = pose7[:, :3]
    return T
