"""Oriented points: the common currency between strands, perception, voxel grids and the metrics.

An oriented point cloud is (xyz [P, 3] m, dirs [P, 3] unit), head frame; a direction is a line (v ~ -v).
Paper, appendix "Data Processing": the strands of a state become a dense oriented point cloud (tangents from the
strand geometry), down-sampled to 50K points for voxelization (`VOXEL_POINTS`) and to 2K for point-based models
(`METRIC_POINTS`). Appendix "Formal Definitions of the Evaluation Metrics": a volumetric state becomes points at
its occupied voxel centres carrying the voxel orientations, down-sampled to 2K (`grid_to_points`).
Down-sampling is uniform random without replacement (seeded), which keeps the density of the cloud.
"""

from __future__ import annotations

import numpy as np

from hairbot.errors import ConfigError
from hairbot.state.grid import HairState

VOXEL_POINTS = 50_000
"""Points a strand state is down-sampled to before voxelization (paper: 50K)."""
METRIC_POINTS = 2_000
"""Points of the fair-comparison protocol and the point-based models (paper: 2K)."""
DENSE_SPACING_M = 0.001
"""Default spacing of points along a strand when densifying, m (a fifth of a 5 mm voxel)."""

Seed = int | np.random.Generator


def strands_to_points(positions: np.ndarray, spacing_m: float = DENSE_SPACING_M) -> tuple[np.ndarray, np.ndarray]:
    """Densify polylines into oriented points: every segment gets ceil(length / spacing) points at the centres
    of equal sub-intervals, each carrying the segment's unit tangent. Zero-length segments give no points.

    positions [S, N, 3] m -> (xyz [P, 3] float32 m, dirs [P, 3] float32 unit).
    """
    segments = _DenseSegments(positions, spacing_m)
    return segments.points(np.arange(segments.total))


def downsample_points(xyz: np.ndarray, dirs: np.ndarray, count: int, seed: Seed = 0) -> tuple[np.ndarray, np.ndarray]:
    """Uniform random subset of `count` points without replacement (all points, in order, when there are no
    more than `count`). xyz, dirs [P, 3] -> [min(P, count), 3] each."""
    xyz, dirs = np.asarray(xyz), np.asarray(dirs)
    if xyz.ndim != 2 or xyz.shape[-1] != 3 or dirs.shape != xyz.shape:
        raise ConfigError(f"downsample_points: expected xyz and dirs [P, 3], received {xyz.shape} and {dirs.shape}")
    pick = _subset(len(xyz), count, seed)
    if pick is None:
        return xyz, dirs
    return xyz[pick], dirs[pick]


def sample_strand_points(
    positions: np.ndarray, count: int, seed: Seed = 0, spacing_m: float = DENSE_SPACING_M
) -> tuple[np.ndarray, np.ndarray]:
    """`downsample_points(*strands_to_points(positions, spacing_m), count, seed)`, bit for bit, without building
    the dense cloud: the subset is drawn over the dense points' indices and only its points are made (a
    paper-scale state densifies to many times the 50K points kept)."""
    segments = _DenseSegments(positions, spacing_m)
    pick = _subset(segments.total, count, seed)
    return segments.points(np.arange(segments.total) if pick is None else pick)


def _subset(total: int, count: int, seed: Seed) -> np.ndarray | None:
    """Sorted indices of a uniform random `count`-subset of range(total); None when total <= count (keep all)."""
    if count < 1:
        raise ConfigError(f"downsample_points: expected count >= 1, received {count}")
    if total <= count:
        return None
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    return np.sort(rng.choice(total, size=count, replace=False))


class _DenseSegments:
    """The non-degenerate segments of strands [S, N, 3] and how many dense points each gets (`strands_to_points`);
    `points(index)` makes the dense points of the given indices."""

    def __init__(self, positions: np.ndarray, spacing_m: float):
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 3 or p.shape[-1] != 3 or p.shape[1] < 2:
            raise ConfigError(f"strands_to_points: expected positions [S, N>=2, 3], received shape {p.shape}")
        if not np.isfinite(p).all():
            raise ConfigError("strands_to_points: positions hold non-finite values")
        if not spacing_m > 0:
            raise ConfigError(f"strands_to_points: expected spacing_m > 0, received {spacing_m}")
        start = p[:, :-1].reshape(-1, 3)  # [S*(N-1), 3]
        delta = (p[:, 1:] - p[:, :-1]).reshape(-1, 3)
        length = np.linalg.norm(delta, axis=-1)
        keep = length > 1e-9
        self.start, self.delta, self.length = start[keep], delta[keep], length[keep]
        self.count = np.maximum(np.ceil(self.length / spacing_m).astype(np.int64), 1)  # points per segment
        self.end = np.cumsum(self.count)  # one past each segment's last point
        self.total = int(self.end[-1]) if len(self.end) else 0

    def points(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seg = np.searchsorted(self.end, index, side="right")
        first = self.end[seg] - self.count[seg]
        frac = (index - first + 0.5) / self.count[seg]  # centre of each sub-interval, in (0, 1)
        xyz = self.start[seg] + frac[:, None] * self.delta[seg]
        dirs = self.delta[seg] / self.length[seg, None]
        return xyz.astype(np.float32), dirs.astype(np.float32)


def grid_to_points(
    state: HairState, count: int | None = METRIC_POINTS, seed: Seed = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Occupied voxel centres with their orientations, down-sampled to `count` (None: all of them).

    state: one unbatched state (numpy or torch) -> (xyz [P, 3] float32 m, dirs [P, 3] float32 unit).
    """
    if state.batch_shape:
        raise ConfigError(f"grid_to_points: expected an unbatched state, received batch shape {state.batch_shape}")
    state = state.to_numpy()
    idx = np.argwhere(state.occupancy)  # [P, 3], C order
    xyz = (np.asarray(state.grid.origin_m) + (idx + 0.5) * state.grid.voxel_m).astype(np.float32)
    dirs = state.orientation[state.occupancy]
    if count is None:
        return xyz, dirs
    return downsample_points(xyz, dirs, count, seed)
