"""The voxel-state layer: a `HairState`'s occupied voxels as points at their centres (head frame, m), coloured
by the voxel's strand orientation (|x|, |y|, |z| as R, G, B)."""

from __future__ import annotations

import numpy as np

from hairbot.state.grid import HairState
from hairbot.viewer.colors import orientation_colors
from hairbot.viewer.payloads import Points

MAX_VOXEL_POINTS = 80_000
"""Most occupied voxels sent; a fuller state sends every k-th (in index order)."""
VOXEL_POINT_FRACTION = 0.6
"""Drawn size of a voxel's point over the voxel edge: smaller than 1 so the hair shows between them."""


def voxel_points(state: HairState, max_points: int = MAX_VOXEL_POINTS) -> Points:
    """Occupied voxels of one (unbatched) numpy state -> Points at most `max_points`,
    VOXEL_POINT_FRACTION * grid.voxel_m across."""
    state = state.to_numpy() if state.is_torch else state
    if state.batch_shape:
        state = state[0]
    occupied = np.argwhere(np.asarray(state.occupancy, dtype=bool))  # [P, 3] voxel index
    if len(occupied) > max_points:
        occupied = occupied[:: int(np.ceil(len(occupied) / max_points))]
    grid = state.grid
    centres = np.asarray(grid.origin_m) + (occupied + 0.5) * grid.voxel_m
    directions = np.asarray(state.orientation)[tuple(occupied.T)]
    return Points(centres, orientation_colors(directions), VOXEL_POINT_FRACTION * grid.voxel_m)


def strands_state(positions: np.ndarray, seed: int = 0) -> HairState:
    """Strands [S, N, 3] m (head frame) voxelized on the default grid (`hairbot.state.voxelize_strands`)."""
    from hairbot.state.voxelize import voxelize_strands

    return voxelize_strands(np.asarray(positions, dtype=np.float64), seed=seed)
