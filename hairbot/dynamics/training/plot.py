"""Loss curves as an RGB image, drawn with OpenCV (no matplotlib): step on x, loss on a log-scale y, ticks,
axis labels, a title and a legend."""

from __future__ import annotations

import math

import cv2
import numpy as np

COLORS = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75))
"""RGB colour of the k-th curve (cycled)."""
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def draw_loss_curves(
    curves: dict[str, list[tuple[float, float]]], title: str = "loss", size: tuple[int, int] = (800, 480)
) -> np.ndarray:
    """`curves`: name -> [(step, loss > 0)]; returns an RGB uint8 image [H, W, 3] (`size` = (W, H)).
    Held-out curves (names starting "eval_") are dashed with markers, in their training curve's colour.
    Empty curves are left out."""
    width, height = size
    image = np.full((height, width, 3), 255, np.uint8)
    left, right, top, bottom = 80, 20, 40, 50
    x0, x1, y0, y1 = left, width - right, height - bottom, top  # pixel box: y0 is the bottom
    points = [(s, v) for c in curves.values() for s, v in c]
    _text(image, title, (left, 25), 0.6)
    cv2.line(image, (x0, y0), (x1, y0), (0, 0, 0), 1)
    cv2.line(image, (x0, y0), (x0, y1), (0, 0, 0), 1)
    _text(image, "step", ((x0 + x1) // 2 - 15, height - 12), 0.5)
    _text(image, "loss (log)", (5, top - 12), 0.45)
    if not points:
        _text(image, "no data yet", ((x0 + x1) // 2 - 50, (y0 + y1) // 2), 0.6)
        return image
    s_lo, s_hi = min(s for s, _ in points), max(s for s, _ in points)
    if s_hi <= s_lo:
        s_lo, s_hi = s_lo - 1, s_hi + 1
    l_lo, l_hi = math.log10(min(v for _, v in points)), math.log10(max(v for _, v in points))
    if l_hi - l_lo < 1e-3:
        l_lo, l_hi = l_lo - 0.5, l_hi + 0.5
    pad = 0.05 * (l_hi - l_lo)
    l_lo, l_hi = l_lo - pad, l_hi + pad

    def px(step: float, value: float) -> tuple[int, int]:
        u = (step - s_lo) / (s_hi - s_lo)
        v = (math.log10(value) - l_lo) / (l_hi - l_lo)
        return int(round(x0 + u * (x1 - x0))), int(round(y0 + v * (y1 - y0)))

    for value in _log_ticks(l_lo, l_hi):
        _, y = px(s_lo, value)
        cv2.line(image, (x0, y), (x1, y), (225, 225, 225), 1)
        cv2.line(image, (x0 - 4, y), (x0, y), (0, 0, 0), 1)
        _text(image, f"{value:.3g}", (5, y + 4), 0.4)
    for step in _linear_ticks(s_lo, s_hi):
        x, _ = px(step, 10**l_lo)
        cv2.line(image, (x, y0), (x, y0 + 4), (0, 0, 0), 1)
        _text(image, f"{step:g}", (x - 10, y0 + 18), 0.4)
    shown = [(n, c) for n, c in curves.items() if c]
    bases = list(dict.fromkeys(n.removeprefix("eval_") for n, _ in shown))
    legend_y = top + 10
    cv2.rectangle(image, (x1 - 158, top), (x1 - 2, top + 8 + 16 * len(shown)), (255, 255, 255), -1)
    cv2.rectangle(image, (x1 - 158, top), (x1 - 2, top + 8 + 16 * len(shown)), (160, 160, 160), 1)
    for name, curve in shown:
        color = COLORS[bases.index(name.removeprefix("eval_")) % len(COLORS)][::-1]  # BGR here, RGB out
        pts = np.array([px(s, v) for s, v in sorted(curve)], np.int32)
        dashed = name.startswith("eval_")
        if len(pts) > 1 and not dashed:
            cv2.polylines(image, [pts], False, color, 2, cv2.LINE_AA)
        elif len(pts) > 1:
            for a, b in zip(pts[:-1], pts[1:]):
                _dashed_line(image, a, b, color)
        for p in pts if dashed or len(pts) == 1 else ():
            cv2.circle(image, tuple(int(c) for c in p), 3, color, -1, cv2.LINE_AA)
        start, end = np.array([x1 - 150, legend_y]), np.array([x1 - 125, legend_y])
        if dashed:
            _dashed_line(image, start, end, color, dash=4)
        else:
            cv2.line(image, tuple(int(c) for c in start), tuple(int(c) for c in end), color, 2)
        _text(image, name, (x1 - 118, legend_y + 4), 0.4)
        legend_y += 16
    return np.ascontiguousarray(image[..., ::-1])


def _log_ticks(l_lo: float, l_hi: float) -> list[float]:
    """Decades inside [10^l_lo, 10^l_hi]; with fewer than two, 1-2-5 steps, or 1..9 over a short range."""
    decades = [10.0**e for e in range(math.ceil(l_lo), math.floor(l_hi) + 1)]
    if len(decades) >= 2:
        return decades
    mantissas = (1, 2, 5) if l_hi - l_lo > 0.7 else (1, 2, 3, 4, 5, 6, 7, 8, 9)
    ticks = []
    for e in range(math.floor(l_lo), math.ceil(l_hi) + 1):
        for m in mantissas:
            v = m * 10.0**e
            if l_lo <= math.log10(v) <= l_hi:
                ticks.append(v)
    return ticks


def _linear_ticks(lo: float, hi: float, count: int = 6) -> list[float]:
    """About `count` round ticks in [lo, hi]."""
    raw = (hi - lo) / max(1, count - 1)
    magnitude = 10 ** math.floor(math.log10(raw))
    step = min((m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw), default=raw)
    first = math.ceil(lo / step) * step
    return [first + i * step for i in range(int((hi - first) / step) + 1)]


def _dashed_line(image: np.ndarray, a: np.ndarray, b: np.ndarray, color: tuple, dash: int = 6) -> None:
    length = float(np.hypot(*(b - a)))
    pieces = max(1, int(length // dash))
    for i in range(0, pieces, 2):
        p = a + (b - a) * (i / pieces)
        q = a + (b - a) * (min(i + 1, pieces) / pieces)
        cv2.line(image, tuple(int(c) for c in p), tuple(int(c) for c in q), color, 2, cv2.LINE_AA)


def _text(image: np.ndarray, text: str, origin: tuple[int, int], scale: float) -> None:
    cv2.putText(image, text, origin, _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
