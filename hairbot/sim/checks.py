"""Physical checks on simulated strands (numpy): what the tests assert and `hairbot sim` reports."""

from __future__ import annotations

import numpy as np

from hairbot.head import HeadModel


def max_stretch(positions: np.ndarray, rest: np.ndarray) -> float:
    """Largest relative segment length change |l / l0 - 1| over all segments. [..., N, 3] each."""
    seg = np.linalg.norm(np.diff(positions, axis=-2), axis=-1)
    seg0 = np.linalg.norm(np.diff(rest, axis=-2), axis=-1)
    return float(np.abs(seg / seg0 - 1.0).max())


def head_penetration(head: HeadModel, positions: np.ndarray, pinned: int = 2) -> float:
    """Deepest strand vertex below the head surface, m (0 if none), skipping the `pinned` scalp vertices.
    positions [..., N, 3] in the head frame."""
    free = np.asarray(positions)[..., pinned:, :].reshape(-1, 3)
    near = free[head.sdf_lower_bound(free) < 0.0]  # only these can be inside (a cheap bound on the distance)
    return float(max(0.0, -head.sdf(near).min())) if len(near) else 0.0


def tool_penetration(
    positions: np.ndarray,
    tip: np.ndarray,
    axis: np.ndarray,
    length: float,
    radius: float,
    pinned: int = 2,
    passes_over: np.ndarray | None = None,
) -> float:
    """Deepest vertex inside the comb capsule (tip, unit axis, length, radius), m (0 if none), skipping the
    `pinned` scalp vertices: the solver cannot move them, so a comb tip pressed onto the scalp reaches them
    (what the comb may do to the scalp is the safety layer's force limit, not a solver property); and the
    root hair the comb passes over (`passes_over`, [..., N] bool: `HairSolver.comb_passes_over`)."""
    keep = np.ones(np.shape(positions)[:-1], dtype=bool)
    keep[..., :pinned] = False
    if passes_over is not None:
        keep &= ~np.asarray(passes_over, dtype=bool)
    p = np.asarray(positions, dtype=np.float64)[keep]
    if len(p) == 0:
        return 0.0
    tip, axis = np.asarray(tip, dtype=np.float64), np.asarray(axis, dtype=np.float64)
    s = np.clip((p - tip) @ axis, 0.0, length)
    dist = np.linalg.norm(p - (tip + s[:, None] * axis), axis=1)
    return float(max(0.0, radius - dist.min()))


def root_drift(positions: np.ndarray, rest: np.ndarray, pinned: int = 2) -> float:
    """Largest distance of a pinned vertex from its rest place, m (head frame)."""
    return float(np.linalg.norm(positions[..., :pinned, :] - rest[..., :pinned, :], axis=-1).max())


def strand_displacement(positions: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Largest vertex displacement of each strand, m. [..., S, N, 3] -> [..., S]."""
    return np.linalg.norm(positions - rest, axis=-1).max(axis=-1)
