"""The voxel-state and motion-map layers: counts, positions in the grid, colours."""

from __future__ import annotations

import numpy as np

from hairbot.state.grid import GridConfig, HairState
from hairbot.state.motion import MotionConfig
from hairbot.viewer.colors import HEAT_RAMP, orientation_colors
from hairbot.viewer.motion import motion_points
from hairbot.viewer.voxels import voxel_points
from tests.viewer.helpers import stroke

GRID = GridConfig(shape=(16, 16, 16), voxel_m=0.01, origin_m=(-0.08, -0.08, -0.08))


def small_state() -> HairState:
    occupancy = np.zeros(GRID.shape, bool)
    orientation = np.zeros((*GRID.shape, 3), np.float32)
    occupancy[2, 3, 4] = occupancy[10, 11, 12] = True
    orientation[2, 3, 4] = (1.0, 0.0, 0.0)
    orientation[10, 11, 12] = (0.0, 0.6, 0.8)
    return HairState(occupancy=occupancy, orientation=orientation, grid=GRID)


def test_voxel_points_at_occupied_centres_coloured_by_orientation():
    points = voxel_points(small_state())
    assert len(points) == 2 and 0 < points.size_m <= GRID.voxel_m
    np.testing.assert_allclose(points.points[0], [-0.08 + 0.025, -0.08 + 0.035, -0.08 + 0.045], atol=1e-6)
    np.testing.assert_array_equal(points.colors[1], orientation_colors(np.array([0.0, 0.6, 0.8])))


def test_voxel_points_are_thinned_to_the_limit():
    state = small_state()
    occupancy = np.ones(GRID.shape, bool)
    full = HairState(
        occupancy=occupancy, orientation=np.broadcast_to(np.float32([0, 0, 1]), (*GRID.shape, 3)), grid=GRID
    )
    assert len(voxel_points(full, max_points=1000)) <= 1000
    assert len(voxel_points(state, max_points=1000)) == 2


def test_motion_points_lie_along_the_stroke_within_the_contact_radius():
    grid = GridConfig()
    config = MotionConfig(num_poses=4)
    st = stroke()
    points = motion_points(st, grid, config)
    assert len(points) > 50
    low, high = np.asarray(grid.origin_m), grid.upper_m
    assert ((points.points >= low) & (points.points <= high)).all()
    # every point is within the contact radius (+ half a voxel diagonal) of some key pose's centre line
    key = st.resample(4)
    radius = config.contact_radius_voxels * grid.voxel_m + 0.5 * np.sqrt(3) * grid.voxel_m
    d = np.full(len(points), np.inf)
    for tip, axis in zip(key.tips, key.axes):
        rel = points.points - tip
        along = np.clip(rel @ axis, 0.0, config.tool_length_m)
        d = np.minimum(d, np.linalg.norm(rel - along[:, None] * axis, axis=-1))
    assert d.max() <= radius + 1e-6
    brightest = points.colors.astype(int).sum(-1).max()
    assert brightest <= HEAT_RAMP[-1].sum() + 1
