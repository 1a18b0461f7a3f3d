"""The keep-out layer, head frame (m), from the safety rules (`hairbot.robot.safety`): a sphere around each eye
(eye radius + the eye margin), the box the tool tip must stay in (edges) and the face region the face rule
watches (edges)."""

from __future__ import annotations

import itertools

import numpy as np

from hairbot.head import EYE_CENTERS, EYE_RADIUS
from hairbot.robot.safety import FACE_BOTTOM_Z, FACE_TOP_Z, SafetyConfig
from hairbot.viewer.payloads import Segments, Sphere

EYE_COLOR = (255, 40, 40)
"""Eye keep-out spheres."""
WORKSPACE_COLOR = (90, 200, 90)
"""Edges of the tool tip's workspace box."""
FACE_COLOR = (255, 120, 160)
"""Edges of the face region."""
FACE_HALF_WIDTH_M = 0.08
"""Half width (x) of the face region box, m: the rule itself is a distance to the face surface, bounded in y
and z only; this closes the box around the face."""
FACE_FRONT_Y_M = 0.02
"""The face region lies in front of this y (head frame), m, as in the face rule."""
FACE_OUTER_Y_M = 0.13
"""Front of the face region box, m: a few cm in front of the nose."""


def box_edges(low: np.ndarray, high: np.ndarray, color: tuple[int, int, int]) -> Segments:
    """The 12 edges of the axis-aligned box [low, high] (each [3] m)."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    corners = np.array(
        [[(low, high)[b][i] for i, b in enumerate(bits)] for bits in itertools.product((0, 1), repeat=3)]
    )
    edges = [(a, b) for a, b in itertools.combinations(range(8), 2) if bin(a ^ b).count("1") == 1]
    return Segments(np.array([[corners[a], corners[b]] for a, b in edges]), np.array(color, np.uint8))


def eye_spheres(config: SafetyConfig = SafetyConfig()) -> list[Sphere]:
    """One keep-out sphere per eye, radius EYE_RADIUS + eye_margin_m."""
    radius = EYE_RADIUS + config.eye_margin_m
    return [Sphere(f"eye_{k}", np.asarray(c, float), radius, EYE_COLOR) for k, c in enumerate(EYE_CENTERS)]


def keepout_edges(config: SafetyConfig = SafetyConfig()) -> Segments:
    """The workspace box's and the face region's edges."""
    face_low = np.array([-FACE_HALF_WIDTH_M, FACE_FRONT_Y_M, FACE_BOTTOM_Z])
    face_high = np.array([FACE_HALF_WIDTH_M, FACE_OUTER_Y_M, FACE_TOP_Z])
    return Segments.join(
        [
            box_edges(np.asarray(config.workspace_min_head), np.asarray(config.workspace_max_head), WORKSPACE_COLOR),
            box_edges(face_low, face_high, FACE_COLOR),
        ]
    )
