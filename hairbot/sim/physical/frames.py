"""Material frames of Cosserat strands from their rest shape, and the signed rest Darboux vectors they hold.

Segment j (vertices j -> j + 1) carries an orthonormal frame (d1, d2, d3), d3 along the segment, stored as
a unit quaternion q_j (xyzw, Warp's order) that rotates the head frame's axes onto (d1, d2, d3). The first
segment's d1 is the head's z axis made perpendicular to it (x where the segment points along z); the
others follow by parallel transport, so the rest shape has no twist. The rest Darboux vector of joint j
(segments j and j + 1) is Omega_j = (2 / l_bar_j) Im(q_j^* q_{j+1}) in segment j's frame, 1/m (l_bar_j:
`material.joint_lengths`): curvature about d1 and d2 and torsion about d3, signed, so a helix keeps its
handedness and a bend its direction.
"""

from __future__ import annotations

import numpy as np

__all__ = ["darboux", "qconj", "qmul", "qrotate", "rest_frames", "rotation_to_quat"]


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternions [..., 4] (xyzw)."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([v, w], axis=-1)


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugates (inverses of unit quaternions) [..., 4]."""
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v [..., 3] rotated by unit quaternions q [..., 4]."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] -> unit quaternions [..., 4] (xyzw, w >= 0), robust at 180 degrees."""
    R = np.asarray(R, np.float64)
    flat = R.reshape(-1, 3, 3)
    q = np.empty((len(flat), 4))
    tr = np.trace(flat, axis1=1, axis2=2)
    diag = np.stack([tr, flat[:, 0, 0], flat[:, 1, 1], flat[:, 2, 2]], axis=1)
    k = np.argmax(diag, axis=1)
    for n, r in enumerate(flat):
        if k[n] == 0:
            s = 2.0 * np.sqrt(1.0 + tr[n])
            q[n] = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
        elif k[n] == 1:
            s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            q[n] = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        elif k[n] == 2:
            s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            q[n] = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            q[n] = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(*R.shape[:-2], 4)


def _transport(d1: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """d1 [G, 3] carried by the least rotation taking unit tangents t0 onto t1 [G, 3]."""
    b = np.cross(t0, t1)
    s = np.linalg.norm(b, axis=-1, keepdims=True)
    c = np.sum(t0 * t1, axis=-1, keepdims=True)
    axis = np.where(s > 1e-12, b / np.maximum(s, 1e-300), 0.0)
    # Rodrigues with angle atan2(s, c) about axis.
    return d1 * c + np.cross(axis, d1) * s + axis * np.sum(axis * d1, axis=-1, keepdims=True) * (1.0 - c)


def rest_frames(rest: np.ndarray) -> np.ndarray:
    """Segment frames of strands [G, N, 3] m as quaternions [G, N - 1, 4] (see the module docstring)."""
    x = np.asarray(rest, np.float64)
    e = np.diff(x, axis=1)
    t = e / np.linalg.norm(e, axis=-1, keepdims=True)  # [G, S, 3]
    G, S = t.shape[:2]
    up = np.broadcast_to([0.0, 0.0, 1.0], (G, 3))
    side = np.broadcast_to([1.0, 0.0, 0.0], (G, 3))
    ref = np.where(np.abs(t[:, 0, 2:3]) > 0.9, side, up)
    d1 = ref - t[:, 0] * np.sum(ref * t[:, 0], axis=-1, keepdims=True)
    d1 /= np.linalg.norm(d1, axis=-1, keepdims=True)
    frames = np.empty((G, S, 3, 3))
    for j in range(S):
        if j:
            d1 = _transport(d1, t[:, j - 1], t[:, j])
            d1 -= t[:, j] * np.sum(d1 * t[:, j], axis=-1, keepdims=True)
            d1 /= np.linalg.norm(d1, axis=-1, keepdims=True)
        frames[:, j] = np.stack([d1, np.cross(t[:, j], d1), t[:, j]], axis=-1)  # columns d1, d2, d3
    q = rotation_to_quat(frames)
    # Neighbouring frames in the same hemisphere (q and -q are one rotation).
    for j in range(1, S):
        flip = np.sum(q[:, j] * q[:, j - 1], axis=-1) < 0
        q[flip, j] *= -1.0
    return q


def darboux(q: np.ndarray, joint_length: np.ndarray) -> np.ndarray:
    """Discrete Darboux vectors [G, N - 2, 3] 1/m of frames q [G, N - 1, 4], joints standing for
    joint_length [G, N - 2] m of strand (`material.joint_lengths`): (2 / l_bar) Im(q_j^* q_{j+1}), the
    relative rotation taken with w >= 0."""
    r = qmul(qconj(q[:, :-1]), q[:, 1:])
    r = np.where(r[..., 3:] < 0, -r, r)
    return 2.0 * r[..., :3] / joint_length[..., None]
