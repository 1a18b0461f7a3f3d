"""Colours of the viewer's layers: the hair ramp (by depth or by displacement), orientation as RGB, the motion
map's heat ramp, and `is_hair_color`, the test that a pixel lies in the hair's colour range.

Every colour is RGB uint8. The hair ramp runs from dark chestnut through copper to gold: saturated warm hues
(saturation >= 0.6, hue 15-50 degrees) that no large surface of the scene has (the skin, table, arm and stand
are all below 0.4 saturation), so a screenshot's hair pixels can be counted: `is_hair_color` accepts 0.45 and
up, as thin anti-aliased lines blend with what lies behind them.
"""

from __future__ import annotations

import numpy as np

HAIR_RAMP = np.array([[70, 30, 12], [150, 62, 18], [214, 122, 30], [246, 196, 66]], dtype=np.float64)
"""Hair colours at ramp positions 0, 1/3, 2/3, 1 (dark chestnut, auburn, copper, gold), RGB 0..255."""
HEAT_RAMP = np.array([[20, 10, 60], [120, 30, 120], [230, 80, 40], [255, 235, 120]], dtype=np.float64)
"""Motion-map heat: far from the tool's centre line (dark violet) to on it (pale yellow), RGB 0..255."""
DEPTH_RANGE_M = (0.06, 0.16)
"""Distances from the head centre that the depth colouring spans, m: inner hair dark, outer hair light."""
DISPLACEMENT_RANGE_M = (0.0, 0.02)
"""Vertex displacements that the displacement colouring spans, m: still dark, 2 cm or more gold."""
HAIR_MIN_SATURATION = 0.45
"""`is_hair_color`: least HSV saturation of a hair pixel."""
HAIR_HUE_DEG = (12.0, 52.0)
"""`is_hair_color`: HSV hue range of a hair pixel, degrees."""


def ramp(values: np.ndarray, low: float, high: float, stops: np.ndarray = HAIR_RAMP) -> np.ndarray:
    """Values [...] mapped linearly from [low, high] (clipped) onto the colour stops [C, 3] -> [..., 3] uint8."""
    values = np.asarray(values, dtype=np.float64)
    span = max(float(high) - float(low), 1e-12)
    u = np.clip((values - low) / span, 0.0, 1.0) * (len(stops) - 1)
    k = np.minimum(np.floor(u).astype(np.int64), len(stops) - 2)
    f = (u - k)[..., None]
    return np.round(stops[k] * (1.0 - f) + stops[k + 1] * f).astype(np.uint8)


def depth_colors(points_head: np.ndarray, depth_range_m: tuple[float, float] = DEPTH_RANGE_M) -> np.ndarray:
    """Points [..., 3] m in the head frame -> [..., 3] uint8, by distance from the head centre (the depth of
    the hair layer: inner dark, outer light)."""
    return ramp(np.linalg.norm(points_head, axis=-1), *depth_range_m)


def displacement_colors(
    points: np.ndarray, reference: np.ndarray, range_m: tuple[float, float] = DISPLACEMENT_RANGE_M
) -> np.ndarray:
    """Points [..., 3] m and where they were (`reference`, same shape) -> [..., 3] uint8 by the distance moved."""
    return ramp(np.linalg.norm(np.asarray(points) - np.asarray(reference), axis=-1), *range_m)


def orientation_colors(directions: np.ndarray) -> np.ndarray:
    """Unit line directions [..., 3] -> [..., 3] uint8, |x|, |y|, |z| as R, G, B (v and -v alike)."""
    d = np.abs(np.asarray(directions, dtype=np.float64))
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    return np.round(40.0 + 215.0 * d).astype(np.uint8)


def heat_colors(closeness: np.ndarray) -> np.ndarray:
    """Closeness [...] in 0..1 (1 on the tool's centre line) -> [..., 3] uint8 on `HEAT_RAMP`."""
    return ramp(closeness, 0.0, 1.0, HEAT_RAMP)


def linear_rgb(colors: np.ndarray) -> np.ndarray:
    """sRGB uint8 [..., 3] -> linear-light RGB uint8 [..., 3]. viser draws per-vertex line colours as linear
    values (a single colour as sRGB), so the server sends line colours through this to show them as given."""
    c = np.asarray(colors, dtype=np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(255.0 * linear).astype(np.uint8)


def is_hair_color(rgb: np.ndarray) -> np.ndarray:
    """RGB uint8 [..., 3] -> bool [...]: in the hair's colour range (saturated warm hue, not too dark)."""
    c = np.asarray(rgb, dtype=np.float64) / 255.0
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    high, low = c.max(axis=-1), c.min(axis=-1)
    saturation = np.where(high > 0, (high - low) / np.maximum(high, 1e-12), 0.0)
    hue = np.degrees(np.arctan2(np.sqrt(3.0) * (g - b), 2.0 * r - g - b)) % 360.0
    return (
        (high >= 0.2)
        & (r >= g)
        & (g >= b)
        & (saturation >= HAIR_MIN_SATURATION)
        & (hue >= HAIR_HUE_DEG[0])
        & (hue <= HAIR_HUE_DEG[1])
    )
