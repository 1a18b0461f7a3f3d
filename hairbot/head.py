"""The mannequin head: one implicit source for the collider mesh, the signed distance field and the regions.

The head is a smooth union of ellipsoids (cranium, face, nose, ears) and a capped neck cylinder, sized like
the paper's mannequin (about 19 cm wide, 25 cm deep, 30 cm tall with face and neck). Everything the rest of
hairbot needs is derived from that one function, so the pieces cannot disagree:

- `build_head_assets` samples it, extracts a watertight triangle mesh (marching cubes) and computes the exact
  signed distance of a regular grid to that mesh (sign from the implicit function); `models/head/` stores both.
- `HeadModel` loads the grid and the mesh; the hair solver samples the grid trilinearly on the device.
- `head_regions` labels points as scalp / face / eye / ear / neck, for root sampling and safety zones.

Head frame: origin at the head centre, y forward (face), z up, x = y x z to the subject's RIGHT (right-handed;
x to the subject's left would make the frame left-handed, which MuJoCo and Pinocchio cannot use).
The mannequin is mirror-symmetric, so only names depend on it. Metres.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

from hairbot.errors import HairFileError
from hairbot.files import atomic_write

# ---------------------------------------------------------------------------------------------------------
# The implicit source. Sizes in metres, head frame.
CRANIUM_CENTER = np.array([0.0, -0.010, 0.025])
CRANIUM_RADII = np.array([0.079, 0.104, 0.092])
FACE_CENTER = np.array([0.0, 0.030, -0.035])
FACE_RADII = np.array([0.060, 0.070, 0.080])
NOSE_CENTER = np.array([0.0, 0.095, -0.015])
NOSE_RADII = np.array([0.013, 0.030, 0.024])
EAR_CENTER = np.array([0.079, -0.010, -0.005])  # the right ear is mirrored in x
EAR_RADII = np.array([0.014, 0.026, 0.032])
NECK_CENTER_XY = np.array([0.0, -0.015])
NECK_RADIUS = 0.052
NECK_Z = (-0.183, -0.040)
BLEND_M = 0.018
"""Smooth-union blend width: wide enough that the junctions have no creases the hair could snag on."""

EYE_CENTERS = np.array([[0.032, 0.086, 0.010], [-0.032, 0.086, 0.010]])
"""Eye centres (subject's right at +x, left at -x), just under the face surface, m; the safety layer keeps out
of spheres around them."""
EYE_RADIUS = 0.018


def _ellipsoid_sdf(p: np.ndarray, center: np.ndarray, radii: np.ndarray) -> np.ndarray:
    # Quilez's bound: exact on the surface, close to the Euclidean distance near it.
    q = (p - center) / radii
    k0 = np.linalg.norm(q, axis=-1)
    k1 = np.linalg.norm(q / radii, axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _neck_sdf(p: np.ndarray) -> np.ndarray:
    radial = np.linalg.norm(p[..., :2] - NECK_CENTER_XY, axis=-1) - NECK_RADIUS
    half = 0.5 * (NECK_Z[1] - NECK_Z[0])
    axial = np.abs(p[..., 2] - 0.5 * (NECK_Z[0] + NECK_Z[1])) - half
    outside = np.linalg.norm(np.stack([np.maximum(radial, 0.0), np.maximum(axial, 0.0)], -1), axis=-1)
    return outside + np.minimum(np.maximum(radial, axial), 0.0)


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1.0 - h) + a * h - k * h * (1.0 - h)


def mannequin_implicit(points: np.ndarray) -> np.ndarray:
    """Implicit function of the mannequin: negative inside, zero on the surface. points [..., 3] m -> [...]."""
    p = np.asarray(points, dtype=np.float64)
    mirrored = p * np.array([-1.0, 1.0, 1.0])
    d = _ellipsoid_sdf(p, CRANIUM_CENTER, CRANIUM_RADII)
    d = _smooth_min(d, _ellipsoid_sdf(p, FACE_CENTER, FACE_RADII), BLEND_M)
    d = _smooth_min(d, _ellipsoid_sdf(p, NOSE_CENTER, NOSE_RADII), 0.5 * BLEND_M)
    d = _smooth_min(d, _ellipsoid_sdf(p, EAR_CENTER, EAR_RADII), 0.5 * BLEND_M)
    d = _smooth_min(d, _ellipsoid_sdf(mirrored, EAR_CENTER, EAR_RADII), 0.5 * BLEND_M)
    return _smooth_min(d, _neck_sdf(p), BLEND_M)


# ---------------------------------------------------------------------------------------------------------
# Regions.
class HeadRegion(IntEnum):
    OTHER = 0
    SCALP = 1
    FACE = 2
    EYE = 3
    EAR = 4
    NECK = 5


def hairline_z(points: np.ndarray) -> np.ndarray:
    """Height of the hairline above each point's azimuth: 6.5 cm at the forehead, 3 cm above the ears, -5 cm
    at the nape (blended by the sine of the azimuth around the cranium centre)."""
    rel = np.asarray(points)[..., :2] - CRANIUM_CENTER[:2]
    s = rel[..., 1] / np.maximum(np.linalg.norm(rel, axis=-1), 1e-9)  # +1 front, -1 back
    return 0.030 + 0.0575 * s - 0.0225 * s * s


def head_regions(points: np.ndarray) -> np.ndarray:
    """Label points on (or near) the head surface with a `HeadRegion`. points [..., 3] m -> int8 [...]."""
    p = np.asarray(points, dtype=np.float64)
    labels = np.full(p.shape[:-1], HeadRegion.OTHER, dtype=np.int8)
    ear = np.zeros(p.shape[:-1], bool)
    for sign in (1.0, -1.0):
        c = EAR_CENTER * np.array([sign, 1.0, 1.0])
        ear |= np.linalg.norm((p - c) / (EAR_RADII + 0.008), axis=-1) < 1.0
    eye = np.zeros(p.shape[:-1], bool)
    for c in EYE_CENTERS:
        eye |= np.linalg.norm(p - c, axis=-1) < EYE_RADIUS + 0.006
    face = (p[..., 1] > 0.02) & (p[..., 2] < hairline_z(p)) & (p[..., 2] > -0.125)
    neck = p[..., 2] < -0.095
    scalp = (p[..., 2] > hairline_z(p)) & ~ear
    labels[neck] = HeadRegion.NECK
    labels[scalp] = HeadRegion.SCALP
    labels[face] = HeadRegion.FACE
    labels[ear] = HeadRegion.EAR
    labels[eye] = HeadRegion.EYE
    return labels


# ---------------------------------------------------------------------------------------------------------
# Assets: mesh + signed distance grid.
def models_dir() -> Path:
    """The repository's `models/` folder (override with HAIRBOT_MODELS)."""
    env = os.environ.get("HAIRBOT_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[1] / "models"


SDF_BLOCK = 4
"""Grid cells per axis of a block of `HeadModel.sdf_lower_bound`'s coarse grid (1 cm at the 2.5 mm voxel)."""


@dataclass(frozen=True)
class HeadModel:
    """Mesh, signed distance grid and regions of the mannequin head, in the head frame."""

    sdf_grid: np.ndarray  # [nx, ny, nz] float32 m, negative inside
    origin: np.ndarray  # [3] m, position of sdf_grid[0, 0, 0]
    voxel: float  # m, grid spacing
    vertices: np.ndarray  # [V, 3] float32 m
    faces: np.ndarray  # [F, 3] int32
    vertex_regions: np.ndarray  # [V] int8 HeadRegion

    @classmethod
    def load(cls, path: str | Path | None = None) -> "HeadModel":
        """Load `models/head/head.npz` (written by `tools/build_head.py`)."""
        path = Path(path) if path is not None else models_dir() / "head" / "head.npz"
        if not path.exists():
            raise HairFileError(path, "head asset missing; run `python tools/build_head.py`")
        try:
            with np.load(path) as z:
                fields = {k: z[k] for k in ("sdf_grid", "origin", "voxel", "vertices", "faces", "vertex_regions")}
        except (OSError, ValueError, KeyError) as exc:
            raise HairFileError(path, f"not a head asset ({exc})") from None
        return cls(
            sdf_grid=fields["sdf_grid"].astype(np.float32),
            origin=fields["origin"].astype(np.float64),
            voxel=float(fields["voxel"]),
            vertices=fields["vertices"].astype(np.float32),
            faces=fields["faces"].astype(np.int32),
            vertex_regions=fields["vertex_regions"].astype(np.int8),
        )

    def save(self, path: str | Path) -> None:
        # float16 keeps ~0.05 mm near the surface, where the solver needs it (relative precision).
        atomic_write(
            path,
            lambda f: np.savez_compressed(
                f,
                sdf_grid=self.sdf_grid.astype(np.float16),
                origin=self.origin,
                voxel=np.float64(self.voxel),
                vertices=self.vertices,
                faces=self.faces,
                vertex_regions=self.vertex_regions,
            ),
        )

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Trilinear sample of the signed distance grid (the same rule the solver's kernel uses). [...,3] -> [...]."""
        g = self._grid_coordinates(points)
        i0 = np.floor(g).astype(np.int64)
        f = g - i0
        out = np.zeros(g.shape[:-1])
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = (
                        (f[..., 0] if dx else 1 - f[..., 0])
                        * (f[..., 1] if dy else 1 - f[..., 1])
                        * (f[..., 2] if dz else 1 - f[..., 2])
                    )
                    out += w * self.sdf_grid[i0[..., 0] + dx, i0[..., 1] + dy, i0[..., 2] + dz]
        return out

    def sdf_lower_bound(self, points: np.ndarray) -> np.ndarray:
        """A value no greater than `sdf` at each point, from a coarse grid: the least node of the
        SDF_BLOCK^3 cells around it (a trilinear value is a weighted mean of its cell's corners). [..., 3] -> [...].
        Cheap (one lookup a point): most points are far from the head, and this bound settles them."""
        block = np.floor(self._grid_coordinates(points)).astype(np.int64) // SDF_BLOCK
        return self._block_minima[block[..., 0], block[..., 1], block[..., 2]]

    def _grid_coordinates(self, points: np.ndarray) -> np.ndarray:
        """Points [..., 3] m in grid units, clamped into the grid (outside it, the boundary's values hold)."""
        g = (np.asarray(points, dtype=np.float64) - self.origin) / self.voxel
        return np.clip(g, 0.0, np.array(self.sdf_grid.shape) - 1.000001)

    @functools.cached_property
    def _block_minima(self) -> np.ndarray:
        """Per block of SDF_BLOCK^3 grid cells, the least of the nodes of its cells (the block's nodes and the
        next block's first ones)."""
        out = self.sdf_grid
        for axis in range(3):
            nodes = out.shape[axis]
            starts = np.arange(0, nodes - 1, SDF_BLOCK)
            own = np.minimum.reduceat(out, starts, axis=axis)  # nodes start .. next start - 1
            shared = np.take(out, np.minimum(starts + SDF_BLOCK, nodes - 1), axis=axis)  # the far corner nodes
            out = np.minimum(own, shared)
        return out

    def sdf_gradient(self, points: np.ndarray, eps: float = 5e-4) -> np.ndarray:
        """Central-difference gradient of `sdf`, normalised (the outward surface normal near the surface). The
        trilinear field's gradient jumps at cell faces and the mesh it was computed from is faceted: an eps of a
        few voxels gives the normal of the surface smoothed over that scale."""
        p = np.asarray(points, dtype=np.float64)
        grad = np.stack([self.sdf(p + eps * e) - self.sdf(p - eps * e) for e in np.eye(3)], axis=-1)
        return grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)

    def face_regions(self) -> np.ndarray:
        """Region of each triangle (its vertices' majority; ties take the first vertex). [F] int8."""
        r = self.vertex_regions[self.faces]
        same01 = r[:, 0] == r[:, 1]
        return np.where(same01 | (r[:, 0] == r[:, 2]), r[:, 0], r[:, 1])

    def sample_surface(
        self, n: int, rng: np.random.Generator, region: HeadRegion = HeadRegion.SCALP
    ) -> tuple[np.ndarray, np.ndarray]:
        """Area-uniform samples of one region of the surface: (points [n,3], outward normals [n,3])."""
        mask = self.face_regions() == region
        if not mask.any():
            raise ValueError(f"head mesh has no faces in region {region.name}")
        tri = self.vertices[self.faces[mask]].astype(np.float64)  # [F, 3, 3]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1)
        pick = rng.choice(len(tri), size=n, p=area / area.sum())
        u, v = rng.random(n), rng.random(n)
        flip = u + v > 1.0
        u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
        t = tri[pick]
        points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
        return points, self.sdf_gradient(points)

    @property
    def bounds(self) -> np.ndarray:
        """[2, 3] axis-aligned bounds of the mesh (min, max), m."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])


@functools.cache
def default_head() -> HeadModel:
    """The shipped mannequin head (loaded once per process)."""
    return HeadModel.load()


def build_head_assets(voxel: float = 0.0025, mesh_voxel: float = 0.002, margin: float = 0.05) -> HeadModel:
    """Sample the implicit head, mesh it and compute the exact signed distance grid to that mesh.

    voxel: spacing of the signed distance grid the solver samples; mesh_voxel: marching-cubes spacing (finer,
    so the mesh follows the implicit surface within a fraction of a millimetre); margin: grid padding, m.
    """
    from scipy.spatial import cKDTree
    from skimage.measure import marching_cubes

    lo = np.array([-0.095, -0.125, -0.185]) - margin
    hi = np.array([0.095, 0.135, 0.120]) + margin
    # Mesh: marching cubes of the implicit on a fine grid.
    axes = [np.arange(lo[i], hi[i] + mesh_voxel, mesh_voxel) for i in range(3)]
    fine = mannequin_implicit(np.stack(np.meshgrid(*axes, indexing="ij"), -1))
    verts, faces, _, _ = marching_cubes(fine, level=0.0, spacing=(mesh_voxel,) * 3)
    verts = verts + lo  # skimage's default winding is outward for a field that is negative inside
    # Exact distance from grid nodes to the mesh: nearest vertex, then the triangles around it.
    shape = np.ceil((hi - lo) / voxel).astype(int) + 1
    nodes = lo + np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1) * voxel
    flat = nodes.reshape(-1, 3)
    _, nearest = cKDTree(verts).query(flat, k=1)
    incident = _vertex_faces(faces, len(verts))  # [V, K] padded with -1
    best = np.full(len(flat), np.inf)
    for column in range(incident.shape[1]):
        f = incident[nearest, column]
        ok = f >= 0
        tri = verts[faces[f[ok]]]
        d = _point_triangle_distance(flat[ok], tri[:, 0], tri[:, 1], tri[:, 2])
        best[ok] = np.minimum(best[ok], d)
    if not np.isfinite(best).all():
        raise RuntimeError("head SDF build: some grid nodes got no finite distance")
    sign = np.where(mannequin_implicit(flat) < 0.0, -1.0, 1.0)
    sdf = (sign * best).reshape(*shape).astype(np.float32)
    return HeadModel(
        sdf_grid=sdf,
        origin=lo,
        voxel=voxel,
        vertices=verts.astype(np.float32),
        faces=faces.astype(np.int32),
        vertex_regions=head_regions(verts),
    )


def _vertex_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    order = np.argsort(faces.ravel(), kind="stable")
    vertex_of = faces.ravel()[order]
    face_of = order // 3
    counts = np.bincount(vertex_of, minlength=n_vertices)
    width = int(counts.max())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(vertex_of)) - starts[vertex_of]
    table = np.full((n_vertices, width), -1, dtype=np.int64)
    table[vertex_of, slot] = face_of
    return table


def _point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance from points to triangles (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    v = np.divide(vb, denom, out=np.zeros_like(vb), where=np.abs(denom) > 1e-30)
    w = np.divide(vc, denom, out=np.zeros_like(vc), where=np.abs(denom) > 1e-30)
    closest = a + ab * v[:, None] + ac * w[:, None]  # interior

    # Edge and vertex regions override the interior solution where they apply.
    def edge(mask, start, direction, num, den):
        # Degenerate (zero-length) edges of sliver triangles give 0/0: take the edge's start point.
        t = np.divide(num, den, out=np.zeros_like(num), where=np.abs(den) > 1e-30)
        closest[mask] = start[mask] + direction[mask] * np.clip(t[mask, None], 0.0, 1.0)

    edge((vc <= 0) & (d1 >= 0) & (d3 <= 0), a, ab, d1, d1 - d3)
    edge((vb <= 0) & (d2 >= 0) & (d6 <= 0), a, ac, d2, d2 - d6)
    edge((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b, c - b, d4 - d3, (d4 - d3) + (d5 - d6))
    closest = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, closest)
    closest = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, closest)
    closest = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, closest)
    return np.linalg.norm(p - closest, axis=-1)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def write_stl(head: HeadModel, path: str | Path, max_faces: int = 40000) -> None:
    """Binary STL of the head mesh for MuJoCo (decimated by vertex clustering when it has too many faces)."""
    verts, faces = head.vertices, head.faces
    if len(faces) > max_faces:
        verts, faces = _cluster_decimate(verts, faces, cell=head.voxel)
    tri = verts[faces].astype(np.float32)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
    record = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["n"], record["v"] = normals, tri
    path = Path(path)
    with open(path, "wb") as f:
        f.write(b"hairbot mannequin head".ljust(80, b" "))
        f.write(np.uint32(len(faces)).tobytes())
        f.write(record.tobytes())


def _cluster_decimate(verts: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    key = np.floor(verts / cell).astype(np.int64)
    _, cluster, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    centers = np.zeros((len(counts), 3))
    np.add.at(centers, cluster, verts)
    centers /= counts[:, None]
    f = cluster[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    return centers.astype(np.float32), f[keep]
