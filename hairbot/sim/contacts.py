"""Inter-strand contacts: particles sorted by contact cell, one contact pass per substep, averaged deltas.

Each substep the particles are sorted by their cell, world by world, of a grid 2 r / n wide (one contact
distance, or half of one in dense hair: `cells_per_reach`), and their positions, substep-start positions,
inverse masses and strands copied in that order (`ContactGrid.build`). A cell's particles then lie side by
side in memory: a query reads them in a run instead of following indices into the strand-ordered arrays,
whose loads would scatter over the whole state. The pass (`inter_strand_contacts`) walks the particles in
cell order too, so neighbouring threads read the same cells, and a row of cells along x is one run.

Not every particle takes part: a strand's contact particles are every m-th vertex back from its tip, m
from `SimConfig.contact_spacing` (`contact_strides`, in `hairbot.sim.contact_layout`), and each stands for
the m vertices around it (its inverse mass over m in a pair's split; its correction moves its neighbours by
hat weights, `apply_contact_deltas`): the pass's work grows with the square of the particles in it.
Lengths in m.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hairbot.errors import ConfigError
from hairbot.sim.contact_layout import (
    CUDA_FULL_CELLS_FROM,
    DENSE_PARTICLES_PER_CELL,
    cells_per_reach,
    contact_strides,
    members_per_strand,
    slots_per_axis,
    strided_members,
)
from hairbot.sim.kernels.colliders import SLACK_ROUNDING
from hairbot.sim.kernels.geometry import EPS
from hairbot.sim.sorted_particles import (
    FAR_AWAY,
    MAX_CONTACT_STRANDS,
    MOVING_M,
    SortedParticles,
    cell_keys,
    cell_of,
    cell_slot,
    gather_sorted,
    list_queries,
    load_tagged,
    on_strand,
    position,
    queries,
)

__all__ = [  # the layout helpers are re-exported: `contacts.contact_strides` and the like
    "CUDA_FULL_CELLS_FROM",
    "DENSE_PARTICLES_PER_CELL",
    "FAR_AWAY",
    "MAX_CONTACT_STRANDS",
    "MOVING_M",
    "ContactGrid",
    "Query",
    "SortedParticles",
    "apply_contact_deltas",
    "cells_per_reach",
    "contact_strides",
    "inter_strand_contacts",
    "members_per_strand",
    "slots_per_axis",
    "strided_members",
]


class ContactGrid:
    """Sorted copies of the particles for the inter-strand contact pass, rebuilt every substep."""

    def __init__(
        self,
        num_worlds: int,
        num_strands: int,
        num_vertices: int,
        radius: float,
        device: wp.context.Device,
        cells_per_reach: int = 1,
        strides: np.ndarray | None = None,
    ):
        """strides: per strand of all worlds, the stride of its contact particles (`contact_strides`); None:
        every particle takes part."""
        if cells_per_reach not in (1, 2, 3):
            raise ConfigError(f"cells_per_reach: expected 1, 2 or 3, received {cells_per_reach}")
        particles_per_world = num_strands * num_vertices
        if strides is None:
            strides = np.ones(num_worlds * num_strands, dtype=np.int32)
        self.count = int(members_per_strand(strides, num_vertices).sum())  # before the members: the check below
        self.num_vertices = num_vertices
        self.device = device
        self.rows = (2 * cells_per_reach + 1) ** 2
        """Rows of cells along x around a particle's: the most threads the row kernel can use per particle."""
        dim = slots_per_axis(max(1, self.count // num_worlds), cells_per_reach)
        slots = num_worlds * dim**3
        if slots >= 2**31:
            raise ConfigError(
                f"inter-strand contacts: {num_worlds} worlds x {dim}^3 cell slots overflow the "
                f"int32 sort keys; run at most {(2**31 - 1) // dim**3} worlds per solver"
            )
        if num_worlds * num_strands > MAX_CONTACT_STRANDS:
            raise ConfigError(
                f"inter-strand contacts: {num_worlds} worlds x {num_strands} strands exceed the "
                f"{MAX_CONTACT_STRANDS} strands a solver's contact pass can tell apart"
            )
        self.key_bits = max(1, (slots - 1).bit_length())
        self.members = wp.array(strided_members(strides, num_vertices), dtype=int, device=device)
        self.strides = wp.array(np.asarray(strides, dtype=np.int32), dtype=int, device=device)
        # The radix sort works in place on arrays twice the sorted length.
        self.keys = wp.zeros(2 * self.count, dtype=int, device=device)
        self.sorted = SortedParticles()
        self.sorted.order = wp.zeros(2 * self.count, dtype=int, device=device)
        self.sorted.slot_of = wp.zeros(num_worlds * particles_per_world, dtype=int, device=device)
        self.sorted.queries = wp.zeros(self.count, dtype=int, device=device)
        self.sorted.query_count = wp.zeros(1, dtype=int, device=device)
        self.querying = wp.zeros(self.count, dtype=int, device=device)
        self.query_first = wp.zeros(self.count, dtype=int, device=device)
        self.delta = wp.zeros(self.count, dtype=wp.vec3, device=device)
        """Per sorted slot: the summed corrections of the last contact pass (cleared by `build`)."""
        self.hits = wp.zeros(self.count, dtype=float, device=device)
        """Per sorted slot: its contacts in the last pass."""
        self.sorted.x = wp.zeros(self.count, dtype=wp.vec4, device=device)
        self.sorted.x_start = wp.zeros(self.count, dtype=wp.vec3, device=device)
        self.sorted.inv_mass = wp.zeros(self.count, dtype=float, device=device)
        self.sorted.start = wp.zeros(slots, dtype=int, device=device)
        self.sorted.end = wp.zeros(slots, dtype=int, device=device)
        self.sorted.cell_width = 2.0 * radius / cells_per_reach
        self.sorted.cells_per_reach = cells_per_reach
        self.sorted.dim = dim
        self.sorted.particles_per_world = particles_per_world

    def build(self, x: wp.array, x_start: wp.array, inv_mass: wp.array) -> None:
        """Sort the contact particles by cell, copy them in that order and list the querying slots. On CUDA the
        query list's scan takes stream-ordered temporary memory: a captured step needs Warp's memory pool
        (on by default where the driver has one)."""
        s, n = self.sorted, self.count
        wp.launch(
            cell_keys,
            n,
            device=self.device,
            inputs=[x, self.members, s.cell_width, s.dim, s.particles_per_world, self.keys, s.order],
        )
        wp.utils.radix_sort_pairs(self.keys, s.order, n, end_bit=self.key_bits)
        s.start.zero_()  # an empty cell reads [0, 0)
        s.end.zero_()
        wp.launch(
            gather_sorted,
            n,
            device=self.device,
            inputs=[
                self.keys,
                x,
                x_start,
                inv_mass,
                self.strides,
                n,
                self.num_vertices,
                s,
                self.delta,
                self.hits,
                self.querying,
            ],
        )
        wp.utils.array_scan(self.querying, self.query_first, inclusive=False)
        wp.launch(list_queries, n, device=self.device, inputs=[self.querying, self.query_first, n, s])

    def collide(self, radius: float, friction: float, threads: int) -> None:
        """The contact pass over the sorted particles (`build` first): corrections and counts into `delta`
        and `hits`; threads per querying particle (at most `rows`)."""
        # Launched over every slot (a CUDA graph fixes the size); threads past the query count return.
        wp.launch(
            inter_strand_contacts,
            (threads, self.count),
            device=self.device,
            inputs=[self.sorted, self.delta, self.hits, radius, friction, threads],
        )


# ---------------------------------------------------------------------------------------- contact pass
@wp.struct
class Query:
    """A querying particle of the contact pass, read once by each thread that takes it."""

    slot: int  # its sorted slot
    x: wp.vec3
    x_start: wp.vec3
    inv_mass: float
    code: float  # its strand's code (`strand_code`)
    world: int
    cell: wp.vec3i


@wp.func
def query_at(s: SortedParticles, i: int, qi: wp.vec4) -> Query:
    """Sorted slot i as a query (qi: its tagged position, `s.x[i]`)."""
    q = Query()
    q.slot = i
    q.x = position(qi)
    q.x_start = s.x_start[i]
    q.inv_mass = s.inv_mass[i]
    q.code = wp.abs(qi[3])
    q.world = s.order[i] // s.particles_per_world
    q.cell = cell_of(q.x, s.cell_width)
    return q


@wp.func
def row_runs(s: SortedParticles, q: Query, r: int, reach: float) -> wp.vec4i:
    """The sorted slots of row r of the (2 n + 1)^2 rows of cells along x around query q's cell that the ball
    of radius 2 r around it cuts, as runs (first, length, first, length). The cells of a row are
    consecutive slots, so their particles are one run of the sorted order, unless the grid wraps there (the
    second run; empty otherwise)."""
    n = s.cells_per_reach
    side = 2 * n + 1
    cw = s.cell_width
    xp, own = q.x, q.cell
    row = wp.vec2i(own[1] + r % side - n, own[2] + r // side - n)
    gap_y = wp.max(wp.abs(xp[1] - (float(row[0]) + 0.5) * cw) - 0.5 * cw, 0.0)
    gap_z = wp.max(wp.abs(xp[2] - (float(row[1]) + 0.5) * cw) - 0.5 * cw, 0.0)
    chord2 = (reach + SLACK_ROUNDING) * (reach + SLACK_ROUNDING) - gap_y * gap_y - gap_z * gap_z
    if chord2 <= 0.0:
        return wp.vec4i(0, 0, 0, 0)  # out of reach (mostly corner rows)
    chord = wp.sqrt(chord2)
    first = wp.max(own[0] - n, int(wp.floor((xp[0] - chord) / cw)))
    last = wp.min(own[0] + n, int(wp.floor((xp[0] + chord) / cw)))
    lo, hi = int(0), int(0)
    wrapped = wp.vec2i(0, 0)  # the run before the grid wraps
    for cx in range(first, last + 1):
        slot = cell_slot(wp.vec3i(cx, row[0], row[1]), q.world, s.dim)
        start, end = int(s.start[slot]), int(s.end[slot])
        if end > start:
            if hi > lo and start != hi:  # not adjacent to the run: the grid wraps here
                wrapped = wp.vec2i(lo, hi - lo)
                lo = start
            elif hi == lo:
                lo = start
            hi = end
    if wrapped[1] > 0:
        return wp.vec4i(wrapped[0], wrapped[1], lo, hi - lo)
    return wp.vec4i(lo, hi - lo, 0, 0)


@wp.func
def pair_contact(
    s: SortedParticles,
    q: Query,
    k: int,
    reach2: float,
    friction: float,
    delta: wp.array(dtype=wp.vec3),
    hits: wp.array(dtype=float),
) -> wp.vec4:
    """Contact of query q with sorted slot k: returns its own correction and 1 (zero: no contact); scatters the
    partner's share to a free partner (into its slot: the slots of a run lie side by side, so a query's
    scattered atomics hit a few cache lines). A pair of two moving particles is the one's with the larger
    slot: the rule is symmetric (the other would find the opposite correction), so each such pair is computed
    once."""
    qk = load_tagged(s.x, k)
    if on_strand(qk, q.code) or (k < q.slot and queries(qk)):
        return wp.vec4(0.0)
    xp, xp_start, wp_ = q.x, q.x_start, q.inv_mass
    xj = position(qk)
    d = xp - xj
    # Squared distances first: most pairs within reach are no contact, and need no square root.
    dist2 = wp.dot(d, d)
    if dist2 >= reach2 or dist2 < EPS * EPS:
        return wp.vec4(0.0)
    gap = xp_start - s.x_start[k]
    target2 = wp.min(reach2, wp.dot(gap, gap))
    if dist2 >= target2:
        return wp.vec4(0.0)
    dist = wp.sqrt(dist2)
    target = wp.sqrt(target2)
    wj = s.inv_mass[k]
    nrm = d / dist
    pen = target - dist
    corr = nrm * pen
    rel = (xp - xp_start) - (xj - s.x_start[k])
    rel_t = rel - nrm * wp.dot(rel, nrm)
    lt = wp.length(rel_t)
    if lt > EPS:
        corr = corr - rel_t * wp.min(friction * pen / lt, 1.0)
    own = corr * (wp_ / (wp_ + wj))
    if wj > 0.0:
        wp.atomic_add(delta, k, -corr * (wj / (wp_ + wj)))
        wp.atomic_add(hits, k, 1.0)
    return wp.vec4(own[0], own[1], own[2], 1.0)


@wp.func
def contacts_in_run(
    s: SortedParticles,
    q: Query,
    lo: int,
    hi: int,
    reach2: float,
    friction: float,
    delta: wp.array(dtype=wp.vec3),
    hits: wp.array(dtype=float),
) -> wp.vec4:
    """Contacts of query q with the sorted slots lo..hi-1 (`pair_contact`): its own summed correction and
    contact count."""
    acc = wp.vec4(0.0)
    for k in range(lo, hi):
        acc += pair_contact(s, q, k, reach2, friction, delta, hits)
    return acc


@wp.kernel
def inter_strand_contacts(
    s: SortedParticles,
    delta: wp.array(dtype=wp.vec3),
    hits: wp.array(dtype=float),
    radius: float,
    friction: float,
    threads_per_particle: int,
):
    """Particle-particle contacts between different strands, launched over (thread, query): thread t of the
    j-th querying particle (`SortedParticles.queries`) takes rows t, t + threads_per_particle, ... of the
    (2 n + 1)^2 rows of 2 n + 1 cells around it (`ContactGrid.rows`, their runs from `row_runs`). A warp is
    one row of 32 queries in cell order: particles of the same few cells, whose rows hold nearly the same
    runs, so its threads loop about as long and read the same candidates.

    A pair is kept from getting closer than min(2 r, its distance at the start of the substep): strands that
    start closer than two radii (dense styles) are not blown apart, but no pair can interpenetrate further.
    Only pairs with a moving particle can newly approach, so only moving particles look for partners (most
    of the hair rests during a stroke); a moving particle writes its own share and scatters the other share
    to its partner (a pair of two moving particles is taken once, by the later slot). Corrections and contacts
    are summed per sorted slot (`ContactGrid.delta`, `.hits`) and averaged per particle (Jacobi,
    `apply_contact_deltas`).

    The cells of a row along x are consecutive slots, so their particles are one run of the sorted order
    (unless a cell is pruned or the grid wraps there): a row is one loop. On CUDA each row can be its own
    thread: in dense hair the cells around a particle hold hundreds of candidates, and one thread walking
    them all waits on each load in turn. On the CPU one thread takes all rows.
    """
    t, j = wp.tid()
    if j >= s.query_count[0]:
        return
    i = s.queries[j]
    q = query_at(s, i, s.x[i])
    reach = 2.0 * radius
    side = 2 * s.cells_per_reach + 1
    acc = wp.vec4(0.0)
    for r in range(t, side * side, threads_per_particle):
        runs = row_runs(s, q, r, reach)
        acc += contacts_in_run(s, q, runs[0], runs[0] + runs[1], reach * reach, friction, delta, hits)
        acc += contacts_in_run(s, q, runs[2], runs[2] + runs[3], reach * reach, friction, delta, hits)
    if acc[3] > 0.0:
        wp.atomic_add(delta, i, wp.vec3(acc[0], acc[1], acc[2]))
        wp.atomic_add(hits, i, acc[3])


@wp.func
def averaged_delta(delta: wp.array(dtype=wp.vec3), hits: wp.array(dtype=float), slot: int, relax: float) -> wp.vec3:
    c = hits[slot]
    if c > 0.0:
        return delta[slot] * (relax / c)
    return wp.vec3(0.0, 0.0, 0.0)


@wp.kernel
def apply_contact_deltas(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    delta: wp.array(dtype=wp.vec3),
    hits: wp.array(dtype=float),
    slot_of: wp.array(dtype=int),
    relax: float,
    strides: wp.array(dtype=int),
    awake: wp.array(dtype=int),
    num_vertices: int,
):
    """Move each free particle by the averaged inter-strand corrections of the contact particles on either
    side of it (summed in their sorted slots), weighted by the hat functions of its strand's stride (at
    stride 1 its own): a contact particle's correction moves the vertices it stands for, as all of them would
    have been moved. A strand so moved is awake."""
    p = wp.tid()
    if inv_mass[p] == 0.0:
        return
    g = p // num_vertices
    v = p - g * num_vertices
    m = strides[g]
    hi = num_vertices - 1 - ((num_vertices - 1 - v) // m) * m  # the first contact particle at or past v
    t = float(hi - v) / float(m)  # the lower one's weight
    base = g * num_vertices
    upper = slot_of[base + hi]
    d = averaged_delta(delta, hits, upper, relax) * (1.0 - t)
    touched = hits[upper] > 0.0
    if t > 0.0 and hi - m >= 0:
        lower = slot_of[base + hi - m]
        d = d + averaged_delta(delta, hits, lower, relax) * t
        touched = touched or hits[lower] > 0.0
    if touched:
        x[p] = x[p] + d
        awake[g] = 1
