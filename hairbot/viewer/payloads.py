"""What the viewer sends for a layer: line segments, points and spheres, as plain arrays in one frame.

The functions that build a layer return one of these; the server (`hairbot.viewer.app`) only forwards them to
viser. Keeping the arrays here lets the tests check counts, ranges and colours without a browser.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairbot.errors import ConfigError


@dataclass(frozen=True)
class Segments:
    """Line segments: points [M, 2, 3] float32 m (start, end), colors [M, 2, 3] uint8 RGB per end."""

    points: np.ndarray
    colors: np.ndarray

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float32).reshape(-1, 2, 3)
        colors = np.asarray(self.colors, dtype=np.uint8)
        if colors.shape == (3,):
            colors = np.broadcast_to(colors, points.shape).copy()
        colors = colors.reshape(-1, 2, 3)
        if colors.shape != points.shape:
            raise ConfigError(f"Segments: expected colors {points.shape}, received {colors.shape}")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "colors", colors)

    def __len__(self) -> int:
        return len(self.points)

    @staticmethod
    def polyline(points: np.ndarray, colors: np.ndarray) -> "Segments":
        """Consecutive points [P, 3] joined, each point's colour [P, 3] (or one [3]) at its ends."""
        points = np.asarray(points, dtype=np.float32)
        colors = np.asarray(colors, dtype=np.uint8)
        if colors.shape == (3,):
            colors = np.broadcast_to(colors, points.shape)
        return Segments(np.stack([points[:-1], points[1:]], axis=1), np.stack([colors[:-1], colors[1:]], axis=1))

    @staticmethod
    def join(parts: "list[Segments]") -> "Segments":
        """All `parts` in one set (an empty set for none)."""
        if not parts:
            return Segments(np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8))
        return Segments(np.concatenate([p.points for p in parts]), np.concatenate([p.colors for p in parts]))


@dataclass(frozen=True)
class Points:
    """A point cloud: points [P, 3] float32 m, colors [P, 3] uint8, drawn `size_m` across."""

    points: np.ndarray
    colors: np.ndarray
    size_m: float

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float32).reshape(-1, 3)
        colors = np.asarray(self.colors, dtype=np.uint8).reshape(-1, 3)
        if colors.shape != points.shape:
            raise ConfigError(f"Points: expected colors {points.shape}, received {colors.shape}")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "colors", colors)

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class Sphere:
    """A translucent sphere: centre [3] m, radius m, RGB colour, opacity 0..1, name for the scene tree."""

    name: str
    center: np.ndarray
    radius_m: float
    color: tuple[int, int, int]
    opacity: float = 0.35
