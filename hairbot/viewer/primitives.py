"""Triangle meshes of MuJoCo's primitive geoms, in the geom's own frame (m), sized as MuJoCo sizes them:
sphere (radius), capsule and cylinder (radius, half length along z), box (half sizes), ellipsoid (radii)."""

from __future__ import annotations

import numpy as np

from hairbot.errors import ModelError


def _grid_faces(rows: int, cols: int, closed: bool = True) -> np.ndarray:
    """Quads of a rows x cols vertex grid (wrapping in cols when `closed`) split into triangles [F, 3]."""
    faces = []
    for r in range(rows - 1):
        for c in range(cols if closed else cols - 1):
            a, b = r * cols + c, r * cols + (c + 1) % cols
            faces += [(a, b, a + cols), (b, b + cols, a + cols)]
    return np.array(faces, dtype=np.int32)


def _lathe(profile: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """A surface of revolution about z: profile [R, 2] (radius, z) from bottom to top -> (vertices, faces)."""
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    radius, z = profile[:, :1], profile[:, 1:]
    vertices = np.concatenate(
        [
            (radius * np.cos(angle))[..., None],
            (radius * np.sin(angle))[..., None],
            np.repeat(z, segments, 1)[..., None],
        ],
        axis=-1,
    ).reshape(-1, 3)
    return vertices, _grid_faces(len(profile), segments)


def sphere(radius: float, segments: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere of `radius` m."""
    theta = np.linspace(-np.pi / 2, np.pi / 2, segments // 2 + 1)
    return _lathe(np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1), segments)


def capsule(radius: float, half_length: float, segments: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z: a cylinder of `half_length` m either side of the origin with hemispherical caps."""
    phi = np.linspace(-np.pi / 2, 0.0, segments // 4 + 1)
    bottom = np.stack([radius * np.cos(phi), -half_length + radius * np.sin(phi)], axis=1)
    top = np.stack([radius * np.cos(-phi[::-1]), half_length + radius * np.sin(-phi[::-1])], axis=1)
    return _lathe(np.concatenate([bottom, top]), segments)


def cylinder(radius: float, half_length: float, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder along z of `half_length` m either side of the origin."""
    h = half_length
    profile = np.array([[0.0, -h], [radius, -h], [radius, -h], [radius, h], [radius, h], [0.0, h]])
    return _lathe(profile, segments)


def box(half_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box with the given half sizes [3] m (flat faces: 4 vertices per side)."""
    hx, hy, hz = (float(v) for v in half_sizes[:3])
    vertices, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            quad = np.zeros((4, 3))
            quad[:, axis] = sign
            quad[:, u] = [-1, 1, 1, -1]
            quad[:, v] = [-1, -1, 1, 1]
            base = len(vertices) * 4
            vertices.append(quad * [hx, hy, hz])
            a, b, c, d = base, base + 1, base + 2, base + 3
            # outward winding: (u x v) points along +axis when the sign is positive
            cross = np.cross(np.eye(3)[u], np.eye(3)[v])[axis]
            faces += [(a, b, c), (a, c, d)] if sign * cross > 0 else [(a, c, b), (a, d, c)]
    return np.concatenate(vertices), np.array(faces, dtype=np.int32)


def ellipsoid(radii: np.ndarray, segments: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """An ellipsoid with radii [3] m along x, y, z."""
    vertices, faces = sphere(1.0, segments)
    return vertices * np.asarray(radii[:3], float), faces


def primitive_mesh(kind: str, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [V, 3] float32 m, faces [F, 3] int32) of the MuJoCo primitive `kind` of `size` [3]."""
    size = np.asarray(size, dtype=np.float64)
    makers = {
        "sphere": lambda: sphere(size[0]),
        "capsule": lambda: capsule(size[0], size[1]),
        "cylinder": lambda: cylinder(size[0], size[1]),
        "box": lambda: box(size),
        "ellipsoid": lambda: ellipsoid(size),
    }
    if kind not in makers:
        raise ModelError(f"geom type {kind!r}: expected one of {sorted(makers)} (or a mesh)")
    vertices, faces = makers[kind]()
    return vertices.astype(np.float32), faces.astype(np.int32)
