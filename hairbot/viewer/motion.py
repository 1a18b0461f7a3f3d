"""The motion-map layer: the voxels a stroke's key tool poses reach (`hairbot.state.motion`), as points at the
voxel centres (head frame, m), coloured by how close the nearest key pose's centre line passes (heat ramp)."""

from __future__ import annotations

import numpy as np

from hairbot.state.grid import GridConfig
from hairbot.state.motion import MotionConfig, motion_map
from hairbot.stroke import Stroke
from hairbot.viewer.colors import heat_colors
from hairbot.viewer.payloads import Points


def motion_points(stroke: Stroke, grid: GridConfig = GridConfig(), config: MotionConfig = MotionConfig()) -> Points:
    """Voxels valid for any key pose of `stroke`'s motion map -> Points; closeness = 1 - (distance to the
    centre line / contact radius), the nearest pose's, in 0..1."""
    field = motion_map(stroke, grid, config).numpy()  # [X, Y, Z, K, 2]
    valid = field[..., 1] > 0
    distance = np.where(valid, field[..., 0], np.inf).min(axis=-1)  # [X, Y, Z]
    index = np.argwhere(np.isfinite(distance))
    centres = np.asarray(grid.origin_m) + (index + 0.5) * grid.voxel_m
    closeness = 1.0 - np.clip(distance[tuple(index.T)], 0.0, 1.0)
    return Points(centres, heat_colors(closeness), 0.6 * grid.voxel_m)
