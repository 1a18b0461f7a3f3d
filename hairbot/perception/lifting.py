"""Lifting: hair masks + depth + camera poses + 2D orientation maps -> oriented 3D points -> `HairState`.

Following Nam et al. 2019 ("Strand-accurate multi-view hair capture"), which the paper uses for its state
estimation, without their strand growing (the state is a voxel grid, not strands):

1. Points: every `stride`-th hair pixel of each view with a valid depth and a confident orientation is
   back-projected to the head frame.
2. Observations: each point is projected into every view. A view *sees* it when the projection lands on a
   confident hair pixel whose depth agrees with the point's within `depth_tolerance_m`; it *contradicts* it
   when the nearest depth around the projection (3 x 3 pixels, for thin strands) lies farther than the point by
   more than the tolerance (the view looks through where the point should be: free space).
3. Direction: a 2D orientation theta at pixel (u, v) back-projects to the plane through the camera centre that
   holds the viewing ray r = K^-1 (u, v, 1) and the image direction d = (cos theta / fx, sin theta / fy, 0);
   its unit normal n = r x d (head frame) is orthogonal to the 3D strand tangent t. The tangent is the least
   eigenvector of sum_j w_j n_j n_j^T over the views that see the point (w_j: their orientation confidence),
   the 3D line whose projections best match the 2D orientations.
4. Multi-view consistency: views whose plane misses the fitted line by more than `max_residual_deg` are
   dropped and the line refitted (`refits` times). A point is kept when at least `min_views` views still see
   it and at most `max_free_space` of its observations contradict it. Its direction is *conditioned* when the
   planes are not all nearly the same (second eigenvalue at least `min_spread` of the weight; 0.15: two views
   about 45 degrees apart): otherwise the line's depth component is barely observed.
5. State: the kept points are voxelized with `hairbot.state.voxelize_points` (structure-tensor orientation);
   all of them mark occupancy; a voxel takes its orientation from its conditioned points where it has any,
   else from the conditioned voxels around it (3 x 3 x 3 structure tensor), else from its own points.
   (Dropping the poorly conditioned points instead cost coverage: at 8 views CD_point p90 grew by 2-3 mm.)

All in numpy, float64, in chunks of `_CHUNK` points; per view the work is one projection of the points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError
from hairbot.perception.cameras import View, head_to_camera, pixel_rays, valid_depth
from hairbot.perception.exceptions import PerceptionError
from hairbot.perception.orientation import OrientationMap
from hairbot.state.grid import GridConfig, HairState, canonical_sign
from hairbot.state.voxelize import voxelize_points


@dataclass(kw_only=True)
class LiftConfig:
    """Multi-view lifting settings."""

    stride: int = 2
    """Take every stride-th hair pixel along x and y of each view as a point."""
    max_points_per_view: int = 20_000
    """At most this many points from one view (a seeded random subset)."""
    min_confidence: float = 0.2
    """A pixel's orientation counts when its confidence is at least this fraction of the view's 99th
    percentile on the mask."""
    depth_tolerance_m: float = 0.005
    """Depth agreement for a view to see a point, and the margin of a free-space contradiction, m."""
    min_views: int = 2
    """Views (the point's own included) that must see a point after outlier rejection."""
    max_residual_deg: float = 12.0
    """A view's plane may miss the fitted line by at most this, degrees."""
    refits: int = 2
    """Outlier-rejection rounds after the first fit."""
    min_spread: float = 0.15
    """Least second eigenvalue of the normalised plane scatter for a conditioned direction (two planes phi
    apart give sin^2(phi / 2): 0.15 ~ 45 degrees)."""
    max_free_space: float = 0.34
    """Largest fraction of a point's observations that may contradict it."""
    seed: int = 0
    """Seed of the per-view point subset."""

    def validate(self) -> "LiftConfig":
        if not (isinstance(self.stride, int) and 1 <= self.stride <= 64):
            raise ConfigError(f"LiftConfig.stride: expected an int in [1, 64], got {self.stride!r}")
        if not (isinstance(self.max_points_per_view, int) and self.max_points_per_view >= 1):
            raise ConfigError(f"LiftConfig.max_points_per_view: expected an int >= 1, got {self.max_points_per_view}")
        if not (isinstance(self.min_views, int) and self.min_views >= 2):
            raise ConfigError(
                f"LiftConfig.min_views: expected an int >= 2 (one view cannot fix a 3D line), got {self.min_views!r}"
            )
        for name, lo, hi in (
            ("min_confidence", 0.0, 1.0),
            ("depth_tolerance_m", 1e-5, 0.1),
            ("max_residual_deg", 0.1, 90.0),
            ("min_spread", 0.0, 0.5),
            ("max_free_space", 0.0, 1.0),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ConfigError(f"LiftConfig.{name}: expected in [{lo}, {hi}], got {value!r}")
        if not (isinstance(self.refits, int) and 0 <= self.refits <= 10):
            raise ConfigError(f"LiftConfig.refits: expected an int in [0, 10], got {self.refits!r}")
        return self


@dataclass
class OrientedPoints:
    """Lifted hair points in the head frame."""

    xyz: np.ndarray
    """[P, 3] float32 m."""
    dirs: np.ndarray
    """[P, 3] float32 unit line directions (sign free)."""
    views: np.ndarray
    """[P] int: views that see the point after outlier rejection."""
    residual_deg: np.ndarray
    """[P] float32: RMS angle between the fitted line and the planes of those views, degrees."""
    source: np.ndarray
    """[P] int: index of the view the point was back-projected from."""
    conditioned: np.ndarray
    """[P] bool: its views' planes are far enough apart (`LiftConfig.min_spread`) to fix the direction's depth
    component; the others are placed well but oriented poorly."""


@dataclass
class LiftResult:
    """The kept points and what happened to the candidates."""

    points: OrientedPoints
    """The oriented points that passed every check."""
    counts: dict = field(default_factory=dict)
    """Candidates, how many each check rejected and how many were kept: {"candidates", "too_few_views",
    "free_space", "kept", "ill_conditioned" (kept, but oriented poorly)}."""


class _Prepared:
    """One view's arrays in the form the projections need."""

    def __init__(self, view: View, orientation: OrientationMap, config: LiftConfig):
        K = view.intrinsics
        self.K, self.R, self.t = K, view.T_head_cam[:3, :3], view.T_head_cam[:3, 3]
        self.h, self.w = K.height, K.width
        depth = np.where(valid_depth(view.depth), view.depth, 0.0).astype(np.float64)
        self.depth = depth
        conf = np.where(view.mask, orientation.confidence, 0.0)
        scale = np.percentile(conf[view.mask], 99) if view.mask.any() else 0.0
        self.weight = np.clip(conf / scale, 0.0, 1.0) if scale > 0 else np.zeros_like(conf)
        self.usable = view.mask & (depth > 0) & (self.weight >= config.min_confidence)
        self.angle = orientation.angle.astype(np.float64)
        padded = np.pad(np.where(depth > 0, depth, np.inf), 1, mode="edge")
        self.nearest = np.minimum.reduce(
            [padded[dy : dy + self.h, dx : dx + self.w] for dy in range(3) for dx in range(3)]
        )  # [H, W] least valid depth in the 3 x 3 neighbourhood (inf: none)


def lift(views: Sequence[View], orientations: Sequence[OrientationMap], config: LiftConfig | None = None) -> LiftResult:
    """Oriented 3D points (head frame) from validated views and their orientation maps (same order)."""
    config = (config or LiftConfig()).validate()
    if len(views) != len(orientations):
        raise ConfigError(f"lift: {len(views)} views but {len(orientations)} orientation maps")
    if len(views) < config.min_views:
        raise PerceptionError(f"lifting needs at least {config.min_views} usable views, received {len(views)}")
    prepared = [_Prepared(v, o, config) for v, o in zip(views, orientations)]
    rng = np.random.default_rng(config.seed)
    xyz_all, source_all = [], []
    for i, p in enumerate(prepared):
        pick = np.zeros_like(p.usable)
        pick[:: config.stride, :: config.stride] = True
        rows, cols = np.nonzero(p.usable & pick)
        if len(rows) > config.max_points_per_view:
            keep = np.sort(rng.choice(len(rows), config.max_points_per_view, replace=False))
            rows, cols = rows[keep], cols[keep]
        rays = pixel_rays(p.K)[rows, cols]  # [P, 3], z = 1
        cam = rays * p.depth[rows, cols, None]
        xyz_all.append(cam @ p.R.T + p.t)
        source_all.append(np.full(len(rows), i))
    xyz = np.concatenate(xyz_all) if xyz_all else np.zeros((0, 3))
    source = np.concatenate(source_all) if source_all else np.zeros(0, int)
    counts = {"candidates": int(len(xyz))}

    fits = [_fit_points(prepared, xyz[lo : lo + _CHUNK], config) for lo in range(0, len(xyz), _CHUNK)]
    tangent, n_seen, spread, contradict, rms = (
        np.concatenate([f[k] for f in fits]) if fits else np.zeros((0, 3) if k == 0 else 0) for k in range(5)
    )
    enough = n_seen >= config.min_views
    conditioned = spread >= config.min_spread
    free = contradict <= config.max_free_space * (n_seen + contradict)
    keep = enough & free
    counts.update(
        too_few_views=int((~enough).sum()),
        free_space=int((enough & ~free).sum()),
        kept=int(keep.sum()),
        ill_conditioned=int((keep & ~conditioned).sum()),
    )
    points = OrientedPoints(
        xyz=xyz[keep].astype(np.float32),
        dirs=tangent[keep].astype(np.float32),
        views=n_seen[keep].astype(np.int64),
        residual_deg=rms[keep].astype(np.float32),
        source=source[keep],
        conditioned=conditioned[keep],
    )
    return LiftResult(points=points, counts=counts)


_CHUNK = 16_384
"""Points lifted together (the observation arrays are [views, chunk, 3] float64)."""


def _fit_points(prepared: list[_Prepared], xyz: np.ndarray, config: LiftConfig) -> tuple[np.ndarray, ...]:
    """Observe points [P, 3] in every view, fit their lines, reject outlier views. -> (tangent [P, 3], views
    seeing [P], spread [P], contradictions [P], rms residual [P] degrees)."""
    count = len(xyz)
    normals = np.zeros((len(prepared), count, 3))
    weights = np.zeros((len(prepared), count))
    contradict = np.zeros(count, int)
    for j, p in enumerate(prepared):
        normals[j], weights[j], bad = _observe(p, xyz, config.depth_tolerance_m)
        contradict += bad
    seen = weights > 0  # [V, P]
    for _ in range(config.refits + 1):
        tangent, spread = _fit(normals, np.where(seen, weights, 0.0))
        miss = np.degrees(np.arcsin(np.clip(np.abs(np.einsum("vpk,pk->vp", normals, tangent)), 0, 1)))
        seen = seen & (miss <= config.max_residual_deg)
    tangent, spread = _fit(normals, np.where(seen, weights, 0.0))
    miss = np.degrees(np.arcsin(np.clip(np.abs(np.einsum("vpk,pk->vp", normals, tangent)), 0, 1)))
    n_seen = seen.sum(0)
    rms = np.sqrt((np.where(seen, miss, 0.0) ** 2).sum(0) / np.maximum(n_seen, 1))
    return tangent, n_seen, spread, contradict, rms


def _observe(p: _Prepared, xyz: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One view's observation of the points: (plane normals [P, 3] head frame, weights [P] (0: not seen),
    contradicts [P] bool)."""
    cam = head_to_camera(xyz, np.block([[p.R, p.t[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
    z = cam[:, 2]
    front = z > 1e-6
    zs = np.where(front, z, 1.0)
    u = p.K.fx * cam[:, 0] / zs + p.K.cx
    v = p.K.fy * cam[:, 1] / zs + p.K.cy
    col, row = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    inside = front & (col >= 0) & (col < p.w) & (row >= 0) & (row < p.h)
    col, row = np.where(inside, col, 0), np.where(inside, row, 0)
    d = p.depth[row, col]
    seen = inside & p.usable[row, col] & (np.abs(d - z) <= tol)
    contradicts = inside & np.isfinite(p.nearest[row, col]) & (p.nearest[row, col] > z + tol)
    theta = p.angle[row, col]
    ray = np.stack([(u - p.K.cx) / p.K.fx, (v - p.K.cy) / p.K.fy, np.ones_like(u)], axis=1)
    direction = np.stack([np.cos(theta) / p.K.fx, np.sin(theta) / p.K.fy, np.zeros_like(u)], axis=1)
    n = np.cross(ray, direction)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    weight = np.where(seen, p.weight[row, col], 0.0)
    return n @ p.R.T, weight, contradicts


def _fit(normals: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least eigenvector of sum_v w n n^T per point, and the normalised second eigenvalue.
    normals [V, P, 3], weights [V, P] -> (tangent [P, 3] unit, spread [P])."""
    scatter = np.einsum("vp,vpi,vpj->pij", weights, normals, normals)  # [P, 3, 3]
    total = weights.sum(0)
    values, vectors = np.linalg.eigh(scatter)
    spread = values[:, 1] / np.maximum(total, 1e-12)
    return vectors[:, :, 0], np.where(total > 0, spread, 0.0)


def points_to_state(points: OrientedPoints, grid: GridConfig = GridConfig()) -> HairState:
    """The lifted points voxelized into a numpy `HairState` (`hairbot.state.voxelize_points`): every point
    marks occupancy; a voxel's orientation comes from its conditioned points where it has any, else from the
    conditioned voxels around it, else from all of its points (module docstring, step 5)."""
    if len(points.xyz) == 0:
        raise PerceptionError("no hair point passed the multi-view checks: the views do not overlap enough")
    every = voxelize_points(points.xyz, points.dirs, grid)
    good = points.conditioned
    if good.all() or not good.any():
        return every
    best = voxelize_points(points.xyz[good], points.dirs[good], grid)
    need = every.occupancy & ~best.occupancy
    near = _neighbour_orientation(best, need)  # [X, Y, Z, 3], 0 where no conditioned voxel is near
    has_near = np.abs(near).sum(-1) > 0
    fallback = np.where(has_near[..., None], near, every.orientation)
    orientation = np.where(best.occupancy[..., None], best.orientation, fallback)
    return HairState(occupancy=every.occupancy, orientation=orientation.astype(np.float32), grid=grid)


def _neighbour_orientation(state: HairState, where: np.ndarray) -> np.ndarray:
    """At the voxels `where` [X, Y, Z] bool, the principal axis of the structure tensor of the occupied voxels'
    orientations in the 3 x 3 x 3 neighbourhood (canonical sign); the zero vector elsewhere and where no
    neighbour is occupied. -> [X, Y, Z, 3]."""
    from scipy.ndimage import uniform_filter

    out = np.zeros((*where.shape, 3))
    if not where.any():
        return out
    ori = np.where(state.occupancy[..., None], state.orientation, 0.0).astype(np.float32)
    lo = np.maximum(np.argwhere(where).min(0) - 1, 0)  # the box around the voxels asked for, one voxel wider
    hi = np.argwhere(where).max(0) + 2
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    o = ori[box]
    entries = [uniform_filter(o[..., r] * o[..., c], size=3, mode="constant") for r, c in zip(_ROWS, _COLS)]
    e = np.stack(entries, axis=-1)[where[box]].astype(np.float64)  # [U, 6]
    tensor = np.stack([e[:, [0, 1, 2]], e[:, [1, 3, 4]], e[:, [2, 4, 5]]], axis=-2)  # [U, 3, 3]
    some = np.abs(e).sum(-1) > 1e-12
    axes = np.zeros((len(e), 3))
    if some.any():
        axes[some] = canonical_sign(np.linalg.eigh(tensor[some])[1][..., -1])
    sub = out[box]
    sub[where[box]] = axes
    return out


_ROWS = (0, 0, 0, 1, 1, 2)
_COLS = (0, 1, 2, 1, 2, 2)
"""Upper-triangle entries (row, column) of a symmetric 3 x 3 tensor, in the order they are stacked."""
