"""Particles sorted by contact cell, the layout the inter-strand contact pass reads (`hairbot.sim.contacts`):
the sorted arrays, the cell keys, positions tagged with their strand and whether they move, and the kernels that
sort and list them. Lengths in m."""

from __future__ import annotations

import warp as wp

from hairbot.sim.kernels.geometry import is_finite3

MOVING_M = wp.constant(1.0e-6)
"""A particle whose prediction left its substep start by more than this, m, counts as moving: only moving
particles look for contact partners."""

FAR_AWAY = wp.constant(wp.vec3(1.0e5, 1.0e5, 1.0e5))
"""Where a non-finite particle is put in the sorted copies: no query can find it, and a NaN never indexes a
cell (the divergence check reports it at its next cadence)."""


@wp.func
def finite_or_far_away(x: wp.vec3) -> wp.vec3:
    if is_finite3(x):
        return x
    return FAR_AWAY


@wp.struct
class SortedParticles:
    """The particles of all worlds in cell order, and each cell's range [start, end) in that order."""

    order: wp.array(dtype=int)  # sorted slot -> particle
    slot_of: wp.array(dtype=int)  # contact particle -> its sorted slot (other particles: unused)
    queries: wp.array(dtype=int)  # the slots whose tag says they query (`queries(x)`), ascending; query_count[0]
    query_count: wp.array(dtype=int)
    x: wp.array(dtype=wp.vec4)  # position and, in w, its strand's code (`tagged_position`)
    x_start: wp.array(dtype=wp.vec3)
    inv_mass: wp.array(dtype=float)
    start: wp.array(dtype=int)  # per cell slot
    end: wp.array(dtype=int)
    cell_width: float
    cells_per_reach: int  # n: a cell is 2 r / n wide, a particle's partners lie in the (2 n + 1)^3 around it
    dim: int  # slots per axis and world: cells dim apart share a slot (the grid wraps around)
    particles_per_world: int


MAX_CONTACT_STRANDS = 2**24 - 1
"""Strands of all worlds whose codes float32 holds exactly (`strand_code`)."""


@wp.func
def strand_code(strand: int) -> float:
    """A sorted particle's strand as its position's w holds it: the global strand + 1 (a particle has no contact
    with its own strand). One 16-byte load then brings a candidate's position and strand: the pass's inner
    loop reads little else."""
    return float(strand + 1)


@wp.func
def tagged_position(x: wp.vec3, strand: int, moving: bool) -> wp.vec4:
    """A sorted particle: its position, and its strand code, negated unless it queries (`queries`)."""
    code = strand_code(strand)
    if not moving:
        code = -code
    return wp.vec4(x[0], x[1], x[2], code)


LOAD_TAGGED = """
#if defined(__CUDA_ARCH__)
struct alignas(16) tagged_t { float x, y, z, w; };
const tagged_t q = reinterpret_cast<const tagged_t*>(a.data)[i];
return wp::vec4(q.x, q.y, q.z, q.w);
#else
return a.data[i];
#endif
"""


@wp.func_native(LOAD_TAGGED)
def load_tagged(a: wp.array(dtype=wp.vec4), i: int) -> wp.vec4:
    """a[i] of a contiguous array (`SortedParticles.x`), on CUDA as one 16-byte load: Warp reads a vec4 as four
    4-byte loads (its alignment is a float's), and the contact pass's inner loop is mostly this read."""
    ...


@wp.func
def position(q: wp.vec4) -> wp.vec3:
    return wp.vec3(q[0], q[1], q[2])


@wp.func
def on_strand(q: wp.vec4, code: float) -> bool:
    return wp.abs(q[3]) == code


@wp.func
def queries(q: wp.vec4) -> bool:
    """Free and moving: it looks for partners (only pairs with a moving particle can newly approach)."""
    return q[3] > 0.0


@wp.func
def cell_of(p: wp.vec3, cell_width: float) -> wp.vec3i:
    return wp.vec3i(
        int(wp.floor(p[0] / cell_width)), int(wp.floor(p[1] / cell_width)), int(wp.floor(p[2] / cell_width))
    )


@wp.func
def cell_slot(cell: wp.vec3i, world: int, dim: int) -> int:
    """Slot of a cell in its world's dim^3 block; dim is a power of two, so & wraps negative cells too."""
    m = dim - 1
    return ((world * dim + (cell[2] & m)) * dim + (cell[1] & m)) * dim + (cell[0] & m)


@wp.kernel
def cell_keys(
    x: wp.array(dtype=wp.vec3),
    members: wp.array(dtype=int),
    cell_width: float,
    dim: int,
    particles_per_world: int,
    keys: wp.array(dtype=int),
    order: wp.array(dtype=int),
):
    q = wp.tid()
    p = members[q]
    keys[q] = cell_slot(cell_of(finite_or_far_away(x[p]), cell_width), p // particles_per_world, dim)
    order[q] = p


@wp.kernel
def gather_sorted(
    keys: wp.array(dtype=int),
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    strides: wp.array(dtype=int),
    count: int,
    num_vertices: int,
    out: SortedParticles,
    delta: wp.array(dtype=wp.vec3),
    hits: wp.array(dtype=float),
    querying: wp.array(dtype=int),
):
    """Copy each contact particle into its sorted slot and mark where each occupied cell's run starts and
    ends; clear the slot's correction sum and contact count for the pass; flag the slots that query. A
    contact particle stands for the m vertices of its strand's stride: its inverse mass is its own over m."""
    i = wp.tid()
    delta[i] = wp.vec3(0.0, 0.0, 0.0)
    hits[i] = 0.0
    key = keys[i]
    if i == 0 or keys[i - 1] != key:
        out.start[key] = i
    if i == count - 1 or keys[i + 1] != key:
        out.end[key] = i + 1
    p = out.order[i]
    out.slot_of[p] = i
    xp = finite_or_far_away(x[p])
    moving = inv_mass[p] > 0.0 and wp.length(xp - x_start[p]) > MOVING_M
    g = p // num_vertices
    out.x[i] = tagged_position(xp, g, moving)
    querying[i] = int(moving)
    out.x_start[i] = x_start[p]
    out.inv_mass[i] = inv_mass[p] / float(strides[g])


@wp.kernel
def list_queries(querying: wp.array(dtype=int), first: wp.array(dtype=int), count: int, out: SortedParticles):
    """The querying slots in ascending order (first: the exclusive prefix sum of the flags), and their count."""
    i = wp.tid()
    if querying[i] != 0:
        out.queries[first[i]] = i
    if i == count - 1:
        out.query_count[0] = first[i] + querying[i]
