"""The tool layers: a stroke's tip path and the comb (its centre line) at a time, in the head frame, and a tip
path in the world frame from arm configurations (the planned or executed tool path)."""

from __future__ import annotations

import numpy as np

from hairbot.stroke import TOOL_LENGTH_M, Stroke
from hairbot.viewer.payloads import Segments

PATH_START = (30, 120, 255)
"""Tip path colour at the stroke's start (blue)."""
PATH_END = (0, 220, 200)
"""Tip path colour at the stroke's end (teal)."""
TOOL_COLOR = (235, 40, 40)
"""The comb's centre line."""
MESS_COLOR = (200, 40, 160)
"""Paths of the strokes that messed the hair (episodes)."""


def _gradient(count: int, start: tuple[int, int, int], end: tuple[int, int, int]) -> np.ndarray:
    f = np.linspace(0.0, 1.0, count)[:, None]
    return np.round(np.asarray(start) * (1 - f) + np.asarray(end) * f).astype(np.uint8)


def tip_path(tips: np.ndarray, start=PATH_START, end=PATH_END) -> Segments:
    """Tip positions [T, 3] m as a polyline coloured from `start` to `end`."""
    tips = np.asarray(tips, dtype=np.float64).reshape(-1, 3)
    if len(tips) < 2:
        return Segments.join([])
    return Segments.polyline(tips, _gradient(len(tips), start, end))


def stroke_path(stroke: Stroke, color: tuple[int, int, int] | None = None) -> Segments:
    """The stroke's tip path (head frame): blue to teal, or all `color`."""
    if color is None:
        return tip_path(stroke.tips)
    return tip_path(stroke.tips, color, color)


def tool_at(stroke: Stroke, t_s: float, length_m: float = TOOL_LENGTH_M) -> Segments:
    """The comb's centre line at time `t_s` (clipped to the stroke): one segment from the tip toward the flange."""
    tip, axis = stroke.at(float(np.clip(t_s, 0.0, stroke.duration_s)))
    tip, axis = np.asarray(tip).reshape(3), np.asarray(axis).reshape(3)
    return Segments(np.stack([tip, tip + length_m * axis])[None], np.array(TOOL_COLOR, np.uint8))
