"""Which particles take part in the inter-strand contacts, and how fine the contact grid is: host-side
(numpy) sizing for `hairbot.sim.contacts.ContactGrid`. Lengths in m.

A strand's contact particles are every m-th vertex back from its tip, m from `SimConfig.contact_spacing`
(`contact_strides`); the grid's cells are 2 r / n wide, n from the hair's density (`cells_per_reach`).
"""

from __future__ import annotations

import math

import numpy as np


def slots_per_axis(particles_per_world: int, cells_per_reach: int = 1) -> int:
    """Cell slots per axis and world: a power of two in [16, 64 n] with about four slots per particle per
    cell of the contact distance (n = cells_per_reach). The cap keeps the slots' start and end arrays small in
    large batches; 64 n cells of the paper's contact distance span a whole head of hair (no two of its cells
    share a slot)."""
    per_axis = (4.0 * particles_per_world) ** (1.0 / 3.0) * cells_per_reach
    return int(min(64 * cells_per_reach, max(16, 2 ** math.ceil(math.log2(per_axis)))))


def contact_strides(rest_positions: np.ndarray, radius: float, spacing: float) -> np.ndarray:
    """Per strand of all worlds [W * S]: m, the stride of its contact particles (every m-th vertex counted
    back from the tip: `strided_members`).

    rest_positions [W, S, N, 3]. m is the largest stride whose rest arc between contact particles stays within
    `spacing` x 2 r, at least 1 (every vertex); spacing 0 keeps every particle. Particles wider than a
    strand's vertex spacing overlap along it: each finds the partners its neighbours along the strand find
    too, and the work grows with the square of the particles in contact.
    """
    rest = np.asarray(rest_positions, dtype=np.float64)
    W, S, N = rest.shape[:3]
    if N < 2 or spacing == 0.0:
        return np.ones(W * S, dtype=np.int32)
    longest = np.linalg.norm(np.diff(rest, axis=2), axis=-1).reshape(W * S, N - 1).max(axis=1)
    stride = np.floor(spacing * 2.0 * radius / np.maximum(longest, 1e-12))
    return np.clip(stride, 1, N - 1).astype(np.int32)


def members_per_strand(strides: np.ndarray, num_vertices: int) -> np.ndarray:
    """Contact particles of each strand at its stride (`strided_members`)."""
    return (num_vertices - 1) // np.asarray(strides, dtype=np.int64) + 1


def strided_members(strides: np.ndarray, num_vertices: int) -> np.ndarray:
    """Global indices (ascending) of the contact particles: vertex v of strand g when (N - 1 - v) % m_g == 0."""
    N = num_vertices
    m = np.asarray(strides, dtype=np.int64)
    per_strand = members_per_strand(m, N)
    first = np.cumsum(per_strand) - per_strand  # each strand's first member in the list
    k = np.arange(per_strand.sum()) - np.repeat(first, per_strand)  # 0 at the member nearest the root
    g = np.repeat(np.arange(len(m)), per_strand)
    return (g * N + N - 1 - (np.repeat(per_strand, per_strand) - 1 - k) * np.repeat(m, per_strand)).astype(np.int32)


DENSE_PARTICLES_PER_CELL = 8.0
"""Particles per occupied cell of one contact distance from which half-width cells pay (`cells_per_reach`)."""


CUDA_FULL_CELLS_FROM = 400_000
"""Contact particles (all worlds) from which full-width cells pay on CUDA whatever the density (`cells_per_reach`)."""


def cells_per_reach(rest_positions: np.ndarray, radius: float, contact_particles: int = 0, cuda: bool = False) -> int:
    """Grid cells per contact distance for a hairstyle: 2 in dense hair, 1 in sparse hair and in large batches
    on CUDA.

    Half-width cells hold half the candidates beyond reach but cost 5 lookups a row instead of 3 and 25 rows
    instead of 9: they pay where many particles share a cell, and cost where few do. On CUDA the extra rows
    are extra threads, which hide latency while few particles query and cost issue slots once the queries
    fill the device, so large batches take full-width cells. rest_positions: the first world's contact
    particles, m; contact_particles: those of all worlds.
    """
    if cuda and contact_particles >= CUDA_FULL_CELLS_FROM:
        return 1
    points = np.asarray(rest_positions, dtype=np.float64).reshape(-1, 3)
    cells = np.floor(points[np.isfinite(points).all(axis=1)] / (2.0 * radius)).astype(np.int64)
    occupied = len(np.unique(cells, axis=0)) if len(cells) else 1
    return 2 if len(cells) / occupied >= DENSE_PARTICLES_PER_CELL else 1
