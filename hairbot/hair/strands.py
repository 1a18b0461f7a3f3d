"""The `Strands` container: a hairstyle as fixed-length polylines in the head frame, and the geometry on them.

positions is float32 [S, N, 3] in metres, head frame (`hairbot.head`), vertex 0 of every strand the root on the
scalp. Every `Strands` is valid by construction: finite, at least two vertices, no degenerate segment.

Preprocessing follows the paper's appendix ("More Details on Simulation"): hairstyles of 10K strands x 100
points are downsampled to 2K strands (`Strands.downsample`, farthest-point sampling on the roots, which keeps
the scalp covered) and every strand is resampled to "appropriate linear density while maintaining its
curvature" (`preprocess`): the solver gives every particle the same mass, so every segment must have the same
rest length. Arc-length resampling gets within the chord error of that; `preprocess` then slides the vertices
along the original polyline until all chords are equal, which leaves the shape (and so the curvature) as it was.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from hairbot.errors import HairbotError

MIN_SEGMENT_M = 1e-7
"""Shortest segment a strand may have, m. Shorter ones have no direction and break the solver's constraints."""


class InvalidStrands(HairbotError, ValueError):
    """Strand positions are malformed: wrong shape, non-finite, or with a zero-length segment or strand."""


@dataclass(frozen=True, eq=False)
class Strands:
    """A hairstyle: S strands of N vertices each, root first, in the head frame."""

    positions: np.ndarray
    """[S, N, 3] float32 m, head frame; vertex 0 of each strand is its root on the scalp."""
    style: str = ""
    """Name of the hairstyle the strands came from ("" when unknown)."""
    twist_gap: int | None = None
    """The simulator's twist constraint index gap k for this style, as for 100-vertex strands (paper: 10..30;
    the solver scales it to other vertex counts); None when unknown."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", _checked_positions(self.positions))
        if not isinstance(self.style, str):
            raise InvalidStrands(f"style must be a str, received {type(self.style).__name__} {self.style!r}")
        gap = self.twist_gap
        if gap is not None and (isinstance(gap, bool) or not isinstance(gap, (int, np.integer)) or gap < 1):
            raise InvalidStrands(f"twist_gap must be None or an int >= 1, received {type(gap).__name__} {gap!r}")
        if gap is not None:
            object.__setattr__(self, "twist_gap", int(gap))

    def __repr__(self) -> str:
        s, n, _ = self.positions.shape
        return f"Strands({s} strands x {n} vertices, style={self.style!r}, twist_gap={self.twist_gap})"

    @classmethod
    def from_polylines(
        cls, polylines: Sequence[np.ndarray], n: int, *, style: str = "", twist_gap: int | None = None
    ) -> "Strands":
        """Strands from variable-length polylines (each [n_i, 3], root first), resampled by arc length to n
        vertices. Repeated consecutive points are dropped first; a polyline with no length raises."""
        _check_vertex_count(n)
        if len(polylines) == 0:
            raise InvalidStrands("expected at least one polyline, received none")
        counts = np.empty(len(polylines), dtype=np.int64)
        cleaned = []
        for i, line in enumerate(polylines):
            p = np.asarray(line, dtype=np.float64)
            if p.ndim != 2 or p.shape[1] != 3:
                raise InvalidStrands(f"polyline {i} must be [n, 3], received shape {p.shape}")
            if not np.isfinite(p).all():
                raise InvalidStrands(f"polyline {i} has non-finite coordinates")
            keep = np.ones(len(p), dtype=bool)
            keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) >= MIN_SEGMENT_M
            p = p[keep]
            if len(p) < 2:
                raise InvalidStrands(f"polyline {i} has zero length ({len(line)} coincident points)")
            cleaned.append(p)
            counts[i] = len(p)
        padded = np.zeros((len(cleaned), int(counts.max()), 3))
        for i, p in enumerate(cleaned):
            padded[i, : len(p)] = p
            padded[i, len(p) :] = p[-1]
        return cls(resample_polylines(padded, counts, n), style=style, twist_gap=twist_gap)

    # ----------------------------------------------------------------------------------------------------
    @property
    def num_strands(self) -> int:
        return self.positions.shape[0]

    @property
    def num_vertices(self) -> int:
        return self.positions.shape[1]

    @property
    def roots(self) -> np.ndarray:
        """[S, 3] float32 m, the root vertex of each strand."""
        return self.positions[:, 0]

    def segment_lengths(self) -> np.ndarray:
        """[S, N-1] float32 m."""
        return np.linalg.norm(np.diff(self.positions, axis=1), axis=-1)

    def lengths(self) -> np.ndarray:
        """[S] float32 m, the arc length of each strand."""
        return self.segment_lengths().sum(axis=1)

    def tangents(self) -> np.ndarray:
        """[S, N, 3] float32 unit tangents: central differences inside, one-sided at root and tip."""
        p = self.positions
        t = np.empty_like(p)
        t[:, 1:-1] = p[:, 2:] - p[:, :-2]
        t[:, 0] = p[:, 1] - p[:, 0]
        t[:, -1] = p[:, -1] - p[:, -2]
        return t / np.linalg.norm(t, axis=-1, keepdims=True)

    def curvatures(self) -> np.ndarray:
        """[S, N-2] float32 1/m, Menger curvature at each interior vertex (1/radius of the circle through it
        and its two neighbours; exact for points on a circle)."""
        return menger_curvature(self.positions)

    def bounds(self) -> np.ndarray:
        """[2, 3] float32 m, axis-aligned (min, max) over all vertices."""
        flat = self.positions.reshape(-1, 3)
        return np.stack([flat.min(axis=0), flat.max(axis=0)])

    # ----------------------------------------------------------------------------------------------------
    def resample(self, n: int) -> "Strands":
        """Each strand resampled to n vertices equally spaced in arc length (linear along the polyline)."""
        _check_vertex_count(n)
        counts = np.full(self.num_strands, self.num_vertices)
        return replace(self, positions=resample_polylines(self.positions, counts, n))

    def downsample(self, count: int, seed: int | np.random.Generator = 0) -> "Strands":
        """`count` strands chosen by farthest-point sampling on the roots, so the kept roots cover the scalp
        evenly (the paper's 10K -> 2K). The seed picks the first root. Strand order follows the original."""
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= self.num_strands:
            raise InvalidStrands(f"downsample count must be an int in 1..{self.num_strands}, received {count!r}")
        keep = farthest_point_indices(self.roots, int(count), seed)
        return replace(self, positions=self.positions[np.sort(keep)])


# ---------------------------------------------------------------------------------------------------------
def preprocess(strands: Strands, n_vertices: int) -> Strands:
    """Resample every strand to `n_vertices` with equal rest lengths (uniform linear density) and its shape.

    The paper's preprocessing step: `resample_polylines(..., equal_chords=True)` on every strand. Every new
    vertex lies on the input polyline and root and tip stay put, so the curvature profile survives up to the
    input's own sampling; on smooth strands the chords come out equal within CHORD_TOLERANCE.
    """
    _check_vertex_count(n_vertices)
    counts = np.full(strands.num_strands, strands.num_vertices)
    return replace(strands, positions=resample_polylines(strands.positions, counts, n_vertices, equal_chords=True))


CHORD_PASSES = 8
"""Most chord re-spacing passes of `resample_polylines(..., equal_chords=True)`; strands stop taking part
once their longest and shortest chord agree within `CHORD_TOLERANCE`."""
CHORD_TOLERANCE = 1e-3


def resample_polylines(positions: np.ndarray, counts: np.ndarray, n: int, *, equal_chords: bool = False) -> np.ndarray:
    """Resample padded polylines to n vertices, float32 [S, n, 3].

    positions [S, M, 3] m, strand i valid in its first counts[i] vertices (the rest is ignored); every strand
    needs a positive length. The new vertices are equally spaced in arc length along each polyline; with
    `equal_chords` they are then re-spaced by cumulative chord length (up to `CHORD_PASSES` times), which
    drives the straight-line segment lengths (the solver's rest lengths) to equal. Limitation: where a strand folds back
    within about one new segment no spacing can follow the fold; such strands keep some unevenness (the passes
    still shrink it) and lose the fold's detail, as any resampling at that resolution must.
    """
    p = np.asarray(positions, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    valid = np.arange(p.shape[1])[None, :] < counts[:, None]  # [S, M]
    seg = np.linalg.norm(np.diff(p, axis=1), axis=-1) * valid[:, 1:]
    arc = np.concatenate([np.zeros((len(p), 1)), np.cumsum(seg, axis=1)], axis=1)
    if (arc[:, -1] <= 0.0).any():
        bad = int(np.flatnonzero(arc[:, -1] <= 0.0)[0])
        raise InvalidStrands(f"strand {bad} has zero length; cannot resample it")
    fraction = np.linspace(0.0, 1.0, n)
    u = arc[:, -1:] * fraction  # [S, n] arc positions of the new vertices
    out = _point_at_arc(p, arc, u)
    todo = np.arange(len(p)) if equal_chords else np.empty(0, dtype=np.int64)
    for _ in range(CHORD_PASSES):
        chord = np.linalg.norm(np.diff(out[todo], axis=1), axis=-1)
        todo = todo[chord.max(axis=1) > (1.0 + CHORD_TOLERANCE) * chord.min(axis=1)]
        if len(todo) == 0:
            break
        chord = np.linalg.norm(np.diff(out[todo], axis=1), axis=-1)
        cum = np.concatenate([np.zeros((len(todo), 1)), np.cumsum(chord, axis=1)], axis=1)
        u[todo] = _interp_rows(cum[:, -1:] * fraction, cum, u[todo])
        out[todo] = _point_at_arc(p[todo], arc[todo], u[todo])
    return out.astype(np.float32)


def farthest_point_indices(points: np.ndarray, count: int, seed: int | np.random.Generator = 0) -> np.ndarray:
    """Indices of `count` points chosen greedily, each the farthest from those already chosen (the first one
    random). The chosen set covers the input within about twice the best possible covering radius."""
    p = np.asarray(points, dtype=np.float64)
    rng = np.random.default_rng(seed)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = rng.integers(len(p))
    dist = ((p - p[chosen[0]]) ** 2).sum(axis=1)  # squared distance to the nearest chosen point
    for k in range(1, count):
        chosen[k] = int(np.argmax(dist))
        np.minimum(dist, ((p - p[chosen[k]]) ** 2).sum(axis=1), out=dist)
    return chosen


def menger_curvature(positions: np.ndarray) -> np.ndarray:
    """[..., N, 3] -> [..., N-2] 1/m: 2 |a x b| / (|a| |b| |a + b|) for consecutive segments a, b."""
    p = np.asarray(positions)
    a = p[..., 1:-1, :] - p[..., :-2, :]
    b = p[..., 2:, :] - p[..., 1:-1, :]
    num = 2.0 * np.linalg.norm(np.cross(a, b), axis=-1)
    den = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1) * np.linalg.norm(a + b, axis=-1)
    return num / np.maximum(den, 1e-30)


# ---------------------------------------------------------------------------------------------------------
def _checked_positions(positions: object) -> np.ndarray:
    p = np.asarray(positions)
    if p.ndim != 3 or p.shape[2] != 3:
        raise InvalidStrands(f"positions must be [S, N, 3], received shape {p.shape}")
    if not (np.issubdtype(p.dtype, np.floating) or np.issubdtype(p.dtype, np.integer)):
        raise InvalidStrands(f"positions must be real numbers, received dtype {p.dtype}")
    if p.shape[0] < 1:
        raise InvalidStrands(f"expected at least one strand, received shape {p.shape}")
    if p.shape[1] < 2:
        raise InvalidStrands(f"strands need at least 2 vertices, received shape {p.shape}")
    p = np.ascontiguousarray(p, dtype=np.float32)
    finite = np.isfinite(p).all(axis=(1, 2))
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise InvalidStrands(f"strand {bad} has non-finite coordinates ({int((~finite).sum())} such strands)")
    seg = np.linalg.norm(np.diff(p, axis=1), axis=-1)
    short = seg < MIN_SEGMENT_M
    if short.any():
        s, k = (int(v) for v in np.argwhere(short)[0])
        what = "zero length" if (seg[s] < MIN_SEGMENT_M).all() else f"a degenerate segment {k}"
        raise InvalidStrands(
            f"strand {s} has {what} (length {seg[s, k]:.3g} m, expected >= {MIN_SEGMENT_M:g} m; "
            f"{int(short.any(axis=1).sum())} such strands)"
        )
    return p


def _check_vertex_count(n: object) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise InvalidStrands(f"vertex count must be an int >= 2, received {type(n).__name__} {n!r}")


def _interp_rows(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Row-wise np.interp: x [S, K], xp [S, M] non-decreasing, fp [S, M] -> [S, K]."""
    seg, frac = _locate(x, xp)
    rows = np.arange(len(x))[:, None]
    return fp[rows, seg] + frac * (fp[rows, seg + 1] - fp[rows, seg])


def _point_at_arc(p: np.ndarray, arc: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Points at arc positions u [S, K] along polylines p [S, M, 3] with cumulative arc [S, M]."""
    seg, frac = _locate(u, arc)
    rows = np.arange(len(p))[:, None]
    a, b = p[rows, seg], p[rows, seg + 1]
    return a + frac[..., None] * (b - a)


def _locate(x: np.ndarray, xp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and fraction of x [S, K] in the rows of xp [S, M] (clamped to the row's range).

    All rows are searched in one call: each row is shifted by a multiple of a span larger than any row, which
    keeps the flattened array sorted. A value on a vertex maps to the end of the segment before it, so the tip
    of a padded row (constant past its end) lands on its last real vertex, never on the padding.
    """
    s, m = xp.shape
    span = float(max(xp.max() - xp.min(), x.max() - x.min(), 1.0)) * 4.0
    offset = (np.arange(s) * span)[:, None]
    flat = (xp - xp[:, :1] + offset).ravel()
    q = np.clip(x, xp[:, :1], xp[:, -1:]) - xp[:, :1] + offset
    idx = np.searchsorted(flat, q.ravel(), side="left").reshape(q.shape) - 1 - (np.arange(s) * m)[:, None]
    idx = np.clip(idx, 0, m - 2)
    rows = np.arange(s)[:, None]
    lo, hi = xp[rows, idx], xp[rows, idx + 1]
    width = hi - lo
    frac = np.where(width > 0, (np.clip(x, xp[:, :1], xp[:, -1:]) - lo) / np.where(width > 0, width, 1.0), 0.0)
    return idx, np.clip(frac, 0.0, 1.0)
