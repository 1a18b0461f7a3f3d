"""Volumetric hair state (paper: "State Representation"): the occupancy + orientation grid, the oriented points
it is made from and turned back into, motion maps of strokes on the same grid, and strand segments traced
through it."""

from hairbot.state.grid import (
    GridConfig,
    HairState,
    canonical_sign,
    orientation_from_unit_cube,
    orientation_to_unit_cube,
)
from hairbot.state.motion import (
    MotionConfig,
    distance_to_tool_path,
    key_poses,
    motion_map,
    motion_map_from_poses,
)
from hairbot.state.points import (
    METRIC_POINTS,
    VOXEL_POINTS,
    downsample_points,
    grid_to_points,
    sample_strand_points,
    strands_to_points,
)
from hairbot.state.segments import SegmentConfig, Segments, trace_point_segments, trace_segments
from hairbot.state.voxelize import voxelize_points, voxelize_points_torch, voxelize_strands

__all__ = [
    "GridConfig",
    "HairState",
    "METRIC_POINTS",
    "MotionConfig",
    "SegmentConfig",
    "Segments",
    "VOXEL_POINTS",
    "canonical_sign",
    "distance_to_tool_path",
    "downsample_points",
    "grid_to_points",
    "key_poses",
    "motion_map",
    "motion_map_from_poses",
    "orientation_from_unit_cube",
    "orientation_to_unit_cube",
    "sample_strand_points",
    "strands_to_points",
    "trace_point_segments",
    "trace_segments",
    "voxelize_points",
    "voxelize_points_torch",
    "voxelize_strands",
]
