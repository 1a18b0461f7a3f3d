"""What the solver derives once from the rest shape and the head: rest angles, the root hair the comb passes
over, and bounds of the head's distance grid. Positions in m, angles in rad."""

from __future__ import annotations

import math

import numpy as np

from hairbot.sim.config import SimConfig


def strand_angles(positions: np.ndarray, gap: int) -> np.ndarray:
    """Angle at vertex i between (i - gap) and (i + gap), rad; pi where undefined. [..., N, 3] -> [..., N]."""
    n = positions.shape[-2]
    out = np.full(positions.shape[:-1], np.pi, dtype=np.float64)
    if n <= 2 * gap:
        return out
    p = positions.astype(np.float64)
    u = p[..., : n - 2 * gap, :] - p[..., gap : n - gap, :]
    v = p[..., 2 * gap :, :] - p[..., gap : n - gap, :]
    cross = np.linalg.norm(np.cross(u, v), axis=-1)
    dot = np.einsum("...i,...i->...", u, v)
    out[..., gap : n - gap] = np.arctan2(cross, dot)
    return out


def root_hair(rest: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """[W, S, N] bool: the free vertices the comb passes over (`SimConfig.roots_slip_under_comb`): rest arc
    from the last pinned vertex under tool_radius + 2 particle radii, and under half the strand's free length,
    so that the comb still combs the outer half of a strand shorter than twice that reach."""
    seg = np.linalg.norm(np.diff(rest, axis=-2), axis=-1)
    pinned = cfg.pinned_vertices
    arc = np.zeros(rest.shape[:-1])
    arc[..., pinned:] = np.cumsum(seg[..., pinned - 1 :], axis=-1)
    reach = np.minimum(cfg.tool_radius + 2.0 * cfg.particle_radius, 0.5 * arc[..., -1:])
    root = arc < reach
    root[..., :pinned] = False
    return root & cfg.roots_slip_under_comb


def distance_grid_bounds(grid: np.ndarray, voxel: float) -> tuple[float, float]:
    """(Lipschitz bound, boundary clearance) of a trilinearly sampled distance grid: each gradient component
    of the interpolant is a weighted mean of neighbour differences over the voxel, so its norm is at most
    sqrt(3) times the steepest such step (1 for an exact distance field); any point outside the grid is at
    least as far from the surface as the least value on the grid's boundary."""
    steepest = max(float(np.abs(np.diff(grid, axis=a)).max()) for a in range(3)) / voxel
    boundary = min(
        float(np.min(face)) for face in (grid[0], grid[-1], grid[:, 0], grid[:, -1], grid[:, :, 0], grid[:, :, -1])
    )
    return math.sqrt(3.0) * max(steepest, 1.0), boundary
