"""The tiny dataset the data tests generate."""

STYLES = ("long_straight_middle", "pixie")
TINY = {  # 2 styles x 4 strokes in 2 worlds x 2 strokes in a row; a fast, coarse solver
    "strands": 60,
    "vertices": 16,
    "worlds": 2,
    "strokes_per_world": 2,
    "segments": 3,
    "max_span": 3,
    "settle_s": 0.1,
    "tool_path": "stroke",
    "voxel_points": 20000,
    "sim": {"dt": 0.02, "substeps": 2, "stretch_iterations": 4, "bending_iterations": 2, "twist_iterations": 2},
    "sampler": {"length_m": [0.03, 0.05], "speed_m_s": [0.1, 0.14], "approach_m": 0.015, "poses": 8},
}
