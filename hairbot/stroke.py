"""Combing strokes and the comb tool: the one action type every layer shares.

A stroke is a sequence of tool poses sampled in time, in the head frame: the tip position and the tool axis
(a unit vector from the tip toward the flange). The tool is a capsule `TOOL_LENGTH_M` long with a
`TOOL_RADIUS_M` tip radius (the paper's 3D-printed comb: 16 cm, 4 mm).

Stroke file (JSON), stable: {"frame": "head", "poses": [{"tip": [x, y, z], "axis": [x, y, z]}, ...],
"duration_s": optional}, metres.

Tool tracks: `ToolTrack` is the comb's pose over time, piecewise linear between knots (a stroke's poses, the
simulator's per-step track, a window of either); `Track` interpolates any values the same way (a joint
trajectory).
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hairbot.errors import HairbotError

if TYPE_CHECKING:
    from hairbot.head import HeadModel

TOOL_LENGTH_M = 0.16
"""Comb length from the tip to the flange mount."""
TOOL_RADIUS_M = 0.004
"""Comb (capsule) radius."""
DEFAULT_SPEED_M_S = 0.10
"""Tip speed used to time a stroke that gives no duration (below the 0.15 m/s near-head cap)."""


class StrokeError(HairbotError, ValueError):
    """A stroke (or stroke file) is malformed."""


@dataclass(frozen=True)
class Stroke:
    """Tool poses in the head frame. tips [T, 3] m; axes [T, 3] unit, tip -> flange; duration_s total."""

    tips: np.ndarray
    axes: np.ndarray
    duration_s: float

    def __post_init__(self) -> None:
        tips = np.asarray(self.tips, dtype=np.float64)
        axes = np.asarray(self.axes, dtype=np.float64)
        if tips.ndim != 2 or tips.shape[1] != 3 or len(tips) < 2:
            raise StrokeError(f"stroke tips must be [T>=2, 3], got shape {tips.shape}")
        if axes.shape != tips.shape:
            raise StrokeError(f"stroke axes shape {axes.shape} != tips shape {tips.shape}")
        if not (np.isfinite(tips).all() and np.isfinite(axes).all()):
            raise StrokeError("stroke holds non-finite tips or axes")
        norms = np.linalg.norm(axes, axis=1)
        if (norms < 1e-6).any():
            raise StrokeError(f"stroke axis {int(np.argmin(norms))} has zero length")
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise StrokeError(f"stroke duration must be > 0 s, got {self.duration_s}")
        object.__setattr__(self, "tips", tips)
        object.__setattr__(self, "axes", axes / norms[:, None])

    @classmethod
    def from_tips(cls, tips: np.ndarray, axes: np.ndarray, speed_m_s: float = DEFAULT_SPEED_M_S) -> "Stroke":
        """A stroke timed by a constant tip speed along its path."""
        tips = np.asarray(tips, dtype=np.float64)
        if tips.ndim != 2 or tips.shape[1] != 3 or len(tips) < 2:
            raise StrokeError(f"stroke tips must be [T>=2, 3], got shape {tips.shape}")
        length = float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum())
        return cls(tips=tips, axes=axes, duration_s=max(length / speed_m_s, 1e-3))

    @property
    def times(self) -> np.ndarray:
        """[T] s, the time of each pose (uniform in arc length of the tip path; uniform in index if it has none)."""
        seg = np.linalg.norm(np.diff(self.tips, axis=0), axis=1)
        total = seg.sum()
        if total < 1e-9:
            return np.linspace(0.0, self.duration_s, len(self.tips))
        return np.concatenate([[0.0], np.cumsum(seg)]) / total * self.duration_s

    @property
    def track(self) -> "ToolTrack":
        """The poses at their `times`, over [0, duration_s] s."""
        return ToolTrack(self.times, self.tips, self.axes).window(0.0, self.duration_s)

    def at(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip and axis at time(s) t s (clamped to [0, duration_s]), interpolated linearly (axis
        renormalised). -> ([..., 3] m, [..., 3] unit)."""
        return self.track.at(t)

    def resample(self, count: int) -> "Stroke":
        """The same stroke as `count` poses uniformly spaced in time (the paper's K key poses)."""
        tip, axis = self.at(np.linspace(0.0, self.duration_s, count))
        return Stroke(tips=tip, axes=axis, duration_s=self.duration_s)

    def to_json(self) -> dict:
        return {
            "frame": "head",
            "poses": [{"tip": t.tolist(), "axis": a.tolist()} for t, a in zip(self.tips, self.axes)],
            "duration_s": self.duration_s,
        }

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1))

    @classmethod
    def from_json(cls, data: dict, source: str = "stroke") -> "Stroke":
        if not isinstance(data, dict) or "poses" not in data:
            raise StrokeError(f"{source}: expected an object with 'poses'")
        if data.get("frame", "head") != "head":
            raise StrokeError(f"{source}: frame must be 'head', got {data.get('frame')!r}")
        poses = data["poses"]
        if not isinstance(poses, list) or len(poses) < 2:
            count = f"{len(poses)} poses" if isinstance(poses, list) else f"a {type(poses).__name__}"
            raise StrokeError(f"{source}: 'poses' must be a list of at least 2 poses, got {count}")
        try:
            tips = np.array([p["tip"] for p in data["poses"]], dtype=np.float64)
            axes = np.array([p["axis"] for p in data["poses"]], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise StrokeError(f"{source}: every pose needs 'tip' and 'axis' as 3 numbers ({exc})") from None
        duration = data.get("duration_s")
        if duration is None:
            return cls.from_tips(tips, axes)
        return cls(tips=tips, axes=axes, duration_s=float(duration))

    @classmethod
    def load(cls, path: str | Path) -> "Stroke":
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise StrokeError(f"{path}: cannot read stroke file ({exc})") from None
        return cls.from_json(data, source=str(path))


def scalp_path(
    directions: np.ndarray, head: "HeadModel", offset: float, center: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Points `offset` m above the head surface along rays from the cranium centre, and the outward normals
    there. directions [T, 3] (any length) -> (points [T, 3] m, normals [T, 3]) in the head frame."""
    from hairbot.head import CRANIUM_CENTER

    c = CRANIUM_CENTER if center is None else np.asarray(center, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    lo, hi = np.zeros(len(d)), np.full(len(d), 0.3)
    for _ in range(40):  # bisection on the signed distance along each ray (inside at 0, outside at 0.3 m)
        mid = 0.5 * (lo + hi)
        inside = head.sdf(c + d * mid[:, None]) < 0.0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    surface = c + d * hi[:, None]
    normals = head.sdf_gradient(surface)
    return surface + normals * offset, normals


STROKE_SMOOTHING_DEGREE = 4
"""Degree of the polynomial (in the arc parameter) fitted to a scalp stroke's surface points and normals."""


def _smooth_along(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Least-squares polynomial fit of values [T, 3] over the parameter t [T] (degree
    `STROKE_SMOOTHING_DEGREE`, fewer for short paths): the head's surface and normals, sampled from a faceted
    mesh on a 2.5 mm grid, jitter by degrees from one 3 mm pose to the next; the tool axes follow the normals,
    and the arm's jerk limit turned that jitter into strokes run 4x slower than commanded. The head is smooth
    at the stroke's scale (<= 12 cm of a ~9 cm radius cranium), so the fit stays within a fraction of a mm."""
    degree = min(STROKE_SMOOTHING_DEGREE, len(t) - 1)
    if degree < 2:
        return values
    basis = np.polynomial.legendre.legvander(2.0 * (t - t[0]) / max(t[-1] - t[0], 1e-12) - 1.0, degree)
    coef, *_ = np.linalg.lstsq(basis, values, rcond=None)
    return basis @ coef


def scalp_stroke(
    head: "HeadModel",
    start_direction: np.ndarray,
    end_direction: np.ndarray,
    *,
    depth: float = 0.006,
    approach: float = 0.05,
    poses: int = 16,
    speed_m_s: float = DEFAULT_SPEED_M_S,
) -> Stroke:
    """A combing stroke along the scalp: approach from `approach` m above the first point, comb along the
    great-circle arc between two directions (from the cranium centre) with the tip `depth` m above the
    scalp and the tool axis along the outward normal, then lift off the same way."""
    a = np.asarray(start_direction, dtype=np.float64)
    b = np.asarray(end_direction, dtype=np.float64)
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    omega = np.arccos(np.clip(a @ b, -1.0, 1.0))
    t = np.linspace(0.0, 1.0, poses)[:, None]
    if omega < 1e-6:
        dirs = np.repeat(a[None], poses, axis=0)
    else:
        dirs = (np.sin((1 - t) * omega) * a + np.sin(t * omega) * b) / np.sin(omega)
    surface, normals = scalp_path(dirs, head, 0.0)
    surface, normals = _smooth_along(surface, t[:, 0]), _smooth_along(normals, t[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tips = surface + normals * depth
    tips = np.concatenate([tips[:1] + normals[:1] * approach, tips, tips[-1:] + normals[-1:] * approach])
    axes = np.concatenate([normals[:1], normals, normals[-1:]])
    return Stroke.from_tips(tips, axes, speed_m_s)


class Track:
    """Values that vary piecewise linearly in time: knots t [L] (non-decreasing, in s, or in solver steps for a
    per-step track) and values [L, C]. Between knots every column is interpolated linearly (`np.interp`);
    before the first knot and after the last the end values hold."""

    def __init__(self, t: np.ndarray, values: np.ndarray):
        t = np.asarray(t, dtype=np.float64)
        values = np.asarray(values, dtype=np.float64)
        if t.ndim != 1 or len(t) < 1 or values.ndim != 2 or len(values) != len(t):
            raise StrokeError(
                f"track: expected knots t [L>=1] and values [L, C], got shapes {t.shape} and {values.shape}"
            )
        if not (np.diff(t) >= 0).all():
            raise StrokeError("track: knot times must be non-decreasing")
        self.t = t
        self.values = values

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Values at time(s) t (the knots' unit): [..., C] for t of shape [...]."""
        return np.stack([np.interp(t, self.t, self.values[:, j]) for j in range(self.values.shape[1])], axis=-1)


class ToolTrack:
    """The comb's pose over time, piecewise linear between knots: tips [L, 3] m and axes [L, 3] (tip -> flange;
    any length > 0, the interpolated axis is renormalised) at knot times t [L] (s, or solver steps for
    `per_step`). A track covers [start, stop], by default its knots' span; `window` restricts it without
    changing the interpolation."""

    def __init__(self, t: np.ndarray, tips: np.ndarray, axes: np.ndarray):
        self._tips = Track(t, tips)
        self._axes = Track(t, axes)
        if self._tips.values.shape[1] != 3 or self._axes.values.shape[1] != 3:
            raise StrokeError(
                f"tool track: expected tips and axes [L, 3], got {self._tips.values.shape} and "
                f"{self._axes.values.shape}"
            )
        self.start = float(self._tips.t[0])
        """First time the track covers (the knots' unit)."""
        self.stop = float(self._tips.t[-1])
        """Last time the track covers."""

    @classmethod
    def per_step(cls, tips: np.ndarray, axes: np.ndarray) -> "ToolTrack":
        """A track sampled once per solver step: pose k at time k, in steps (tips, axes [L, 3])."""
        return cls(np.arange(len(tips)), tips, axes)

    def window(self, t0: float, t1: float) -> "ToolTrack":
        """The part of the track from t0 to t1 (t0 <= t1, the knots' unit): the same knots and interpolation,
        clamped to [t0, t1]."""
        if not t0 <= t1:
            raise StrokeError(f"tool track window: expected t0 <= t1, got {t0} > {t1}")
        part = copy.copy(self)
        part.start, part.stop = float(t0), float(t1)
        return part

    def at(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip and unit axis at time(s) t, clamped to [start, stop]. -> (tips [..., 3] m, axes [..., 3])."""
        t = np.clip(np.asarray(t, dtype=np.float64), self.start, self.stop)
        axis = self._axes.at(t)
        return self._tips.at(t), axis / np.linalg.norm(axis, axis=-1, keepdims=True)

    def key_poses(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """`count` poses uniform in time from start to stop (the paper's K key poses).
        -> (tips [count, 3] m, unit axes [count, 3])."""
        return self.at(np.linspace(self.start, self.stop, count))
