"""The hair layer: strands [S, N, 3] (head frame, m) as S * (N - 1) line segments, coloured by depth (distance
from the head centre) or by displacement (distance of each vertex from a reference: the initial, the goal, the
state before the stroke)."""

from __future__ import annotations

from typing import Literal

import numpy as np

from hairbot.errors import ConfigError
from hairbot.viewer.colors import DEPTH_RANGE_M, DISPLACEMENT_RANGE_M, depth_colors, displacement_colors
from hairbot.viewer.payloads import Segments

ColorBy = Literal["depth", "displacement"]
COLOR_MODES: tuple[str, ...] = ("depth", "displacement")
"""How the hair may be coloured (`strand_segments`'s color_by)."""


def check_strands(positions: np.ndarray, what: str = "strands") -> np.ndarray:
    """`positions` as float32 [S, N >= 2, 3], finite; raises ConfigError naming `what` otherwise."""
    positions = np.asarray(positions, dtype=np.float32)
    if positions.ndim != 3 or positions.shape[-1] != 3 or positions.shape[1] < 2:
        raise ConfigError(f"{what}: expected [S, N >= 2, 3] m, received shape {positions.shape}")
    if not np.isfinite(positions).all():
        raise ConfigError(f"{what}: holds non-finite positions")
    return positions


def strand_segments(
    positions: np.ndarray,
    color_by: ColorBy = "depth",
    reference: np.ndarray | None = None,
    *,
    depth_range_m: tuple[float, float] = DEPTH_RANGE_M,
    displacement_range_m: tuple[float, float] = DISPLACEMENT_RANGE_M,
    max_segments: int | None = None,
) -> Segments:
    """Strands [S, N, 3] m -> Segments [S * (N - 1)] in the strands' frame. color_by "displacement" needs
    `reference` [S, N, 3] (the same strands elsewhere); without one every vertex counts as still.
    max_segments: send every k-th strand (the smallest k) so that at most this many segments go."""
    if color_by not in COLOR_MODES:
        raise ConfigError(f"color_by: expected one of {list(COLOR_MODES)}, received {color_by!r}")
    positions = check_strands(positions)
    if color_by == "depth":
        colors = depth_colors(positions, depth_range_m)
    else:
        ref = positions if reference is None else check_strands(reference, "reference strands")
        if ref.shape != positions.shape:
            raise ConfigError(f"reference strands: expected shape {positions.shape}, received {ref.shape}")
        colors = displacement_colors(positions, ref, displacement_range_m)
    if max_segments is not None and positions.shape[0] * (positions.shape[1] - 1) > max_segments:
        stride = int(np.ceil(positions.shape[0] * (positions.shape[1] - 1) / max(int(max_segments), 1)))
        positions, colors = positions[::stride], colors[::stride]
    points = np.stack([positions[:, :-1], positions[:, 1:]], axis=2)  # [S, N-1, 2, 3]
    colors = np.stack([colors[:, :-1], colors[:, 1:]], axis=2)
    return Segments(points.reshape(-1, 2, 3), colors.reshape(-1, 2, 3))
