"""What callers hand the solver, checked: rest positions, head poses and twist gaps."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hairbot.errors import HairbotError
from hairbot.sim.frames import pose7

PAPER_VERTICES = 100
"""The paper's vertices per strand, the unit of its twist gaps (10..30)."""


class HairInputError(HairbotError, ValueError):
    """Strand positions, poses or gaps given to the solver are malformed."""


def scaled_twist_gap(gap: int, num_vertices: int) -> int:
    """A twist gap given for the paper's 100-vertex strands, as an index gap on `num_vertices` vertices."""
    return max(2, int(round(gap * (num_vertices - 1) / (PAPER_VERTICES - 1))))


def check_positions(rest_positions: np.ndarray) -> np.ndarray:
    """Rest positions [S, N, 3] or [B, S, N, 3] m as float64 [B, S, N, 3]; raises HairInputError naming the first
    world, strand and vertex or segment that is non-finite or has zero length."""
    rest = np.asarray(rest_positions, dtype=np.float64)
    if rest.ndim == 3:
        rest = rest[None]
    if rest.ndim != 4 or rest.shape[-1] != 3:
        raise HairInputError(f"rest positions must be [S, N, 3] or [B, S, N, 3], got shape {rest.shape}")
    if rest.shape[1] < 1 or rest.shape[2] < 3:
        raise HairInputError(f"need >= 1 strand of >= 3 vertices, got shape {rest.shape}")
    bad = ~np.isfinite(rest).all(axis=(-1, -2))
    if bad.any():
        w, s = np.argwhere(bad)[0]
        what = "root" if not np.isfinite(rest[w, s, 0]).all() else "vertex"
        raise HairInputError(f"world {w} strand {s} has a non-finite {what} position")
    seg = np.linalg.norm(np.diff(rest, axis=2), axis=-1)
    if (seg < 1e-6).any():
        w, s, i = np.argwhere(seg < 1e-6)[0]
        raise HairInputError(
            f"world {w} strand {s} segment {i} has zero length ({seg[w, s, i]:.2e} m); resample the strands"
        )
    return rest


def check_poses(T: np.ndarray, worlds: int) -> np.ndarray:
    """Head poses [worlds, 4, 4] (finite, orthonormal rotations) as Warp transforms [worlds, 7]."""
    if T.shape != (worlds, 4, 4):
        raise HairInputError(f"head poses must be [{worlds}, 4, 4], got {T.shape}")
    if not np.isfinite(T).all():
        raise HairInputError("head pose holds non-finite values")
    R = T[:, :3, :3]
    if np.abs(np.einsum("wji,wjk->wik", R, R) - np.eye(3)).max() > 1e-5:
        raise HairInputError("head pose rotation is not orthonormal")
    return pose7(T)


def world_gaps(gap: int | Sequence[int], worlds: int, num_vertices: int) -> list[int]:
    """Twist gaps, one for all worlds or one per world, given for the paper's strands, as index gaps on
    `num_vertices` vertices (`scaled_twist_gap`)."""
    gaps = [int(gap)] * worlds if np.isscalar(gap) else [int(g) for g in gap]
    if len(gaps) != worlds:
        raise HairInputError(f"expected one twist gap or {worlds} (one per world), got {len(gaps)}")
    if min(gaps) < 2:
        raise HairInputError(f"twist gaps must be >= 2, got {gaps}")
    return [scaled_twist_gap(g, num_vertices) for g in gaps]
