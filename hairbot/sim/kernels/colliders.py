"""The colliders a strand meets inside its solve: the head (a signed distance grid that moves with the head
pose) and the comb (a capsule swept between its poses at the start and end of a substep), and the
per-particle contact record the velocity update's friction reads. Lengths in m, velocities in m/s.
"""

import warp as wp

from hairbot.sim.kernels.geometry import EPS, closest_on_segment, rotate_between, sdf_sample, segment_segment_params


@wp.struct
class HeadCollider:
    """The head: its signed distance grid (head frame, m) and contact data."""

    sdf: wp.array3d(dtype=float)
    margin: wp.array(dtype=float)  # per particle: contact distance to the head, m (see HairSolver)
    slack: wp.array(dtype=float)  # per particle, this substep: how far it may move from x_start untouched, m
    lipschitz: float  # bound on the sampled distance's gradient norm (sqrt(3) x the grid's steepest step)
    boundary_clearance: float  # least distance on the grid's boundary (points outside are at least this far)
    origin: wp.vec3  # the grid's first sample, head frame, m
    inv_voxel: float  # 1 / grid spacing, 1/m
    friction: float  # Coulomb coefficient


@wp.struct
class ToolCollider:
    """The comb: a capsule of `radius` around a core segment `length` long from its tip along its axis."""

    radius: float  # m
    length: float  # m
    friction: float  # Coulomb coefficient
    slack: wp.array(dtype=float)  # per particle, this substep: how far it may move from x_start untouched, m
    touches: wp.array(dtype=int)  # per particle: 0 where the comb passes over it (root hair, see HairSolver)


@wp.struct
class ContactRecord:
    """Per-particle contact state of the current substep, read by the friction in the velocity update."""

    normal: wp.array(dtype=wp.vec3)
    depth: wp.array(dtype=float)  # summed normal correction this substep, m
    velocity: wp.array(dtype=wp.vec3)  # collider velocity at the contact, m/s
    friction: wp.array(dtype=float)  # Coulomb coefficient of that collider
    kind: wp.array(dtype=int)  # CONTACT_HEAD or CONTACT_TOOL: the last collider touched


SLACK_ROUNDING = wp.constant(1.0e-5)  # m, covers float32 rounding of the distances a slack skips
CONTACT_HEAD = wp.constant(1)
"""`ContactRecord.kind` of a head contact."""
CONTACT_TOOL = wp.constant(2)
"""`ContactRecord.kind` of a comb contact."""


@wp.func
def record_contact(rec: ContactRecord, p: int, n: wp.vec3, depth: float, vel: wp.vec3, mu: float, kind: int):
    """Record a contact of particle p: normal n, correction depth (m, summed), collider velocity (m/s)."""
    rec.normal[p] = n
    rec.depth[p] = rec.depth[p] + depth
    rec.velocity[p] = vel
    rec.friction[p] = mu
    rec.kind[p] = kind


@wp.func
def head_contact(xp: wp.vec3, xs: wp.vec3, head: HeadCollider, pose: wp.transform, p: int):
    """Outward normal (world) and depth by which particle p at xp (xs at the substep start) overlaps the head
    by more than its margin (depth <= 0: no contact). A particle still within its slack of xs is known to be
    clear (`head_slack`) and skips the distance field."""
    if wp.length(xp - xs) < head.slack[p]:
        return wp.vec3(0.0, 0.0, 0.0), 0.0
    radius = head.margin[p]
    s = sdf_sample(head.sdf, head.origin, head.inv_voxel, wp.transform_point(wp.transform_inverse(pose), xp))
    grad = wp.vec3(s[0], s[1], s[2])
    gl = wp.length(grad)
    if s[3] >= radius or gl < EPS:
        return wp.vec3(0.0, 0.0, 0.0), 0.0
    return wp.transform_vector(pose, grad / gl), radius - s[3]


@wp.func
def head_slack(xs: wp.vec3, head: HeadCollider, pose: wp.transform, p: int) -> float:
    """How far particle p may move from its substep-start position xs before it can touch the head (this
    substep's pose): its clearance beyond the margin over the distance field's Lipschitz bound (a point
    outside the grid is at least the boundary's clearance away). Most of a long hairstyle is centimetres off
    the scalp, so most of its contact checks end here instead of reading the grid."""
    s = sdf_sample(head.sdf, head.origin, head.inv_voxel, wp.transform_point(wp.transform_inverse(pose), xs))
    return (wp.min(s[3], head.boundary_clearance) - head.margin[p]) / head.lipschitz - SLACK_ROUNDING


@wp.func
def head_velocity(xp: wp.vec3, pose: wp.transform, pose_prev: wp.transform, inv_dt: float) -> wp.vec3:
    """Velocity of the head's material point at xp over the substep."""
    ph = wp.transform_point(wp.transform_inverse(pose), xp)
    return (xp - wp.transform_point(pose_prev, ph)) * inv_dt


@wp.func
def collide_head(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    i: int,
    head: HeadCollider,
    pose: wp.transform,
    pose_prev: wp.transform,
    inv_dt: float,
    rec: ContactRecord,
    p: int,
):
    """Vertex i of the strand's positions x (x_start at the substep start) vs the head; its contact is
    recorded at particle p."""
    xp = x[i]
    n, depth = head_contact(xp, x_start[i], head, pose, p)
    if depth > 0.0:
        x[i] = xp + n * depth
        record_contact(rec, p, n, depth, head_velocity(xp, pose, pose_prev, inv_dt), head.friction, CONTACT_HEAD)


@wp.func
def tool_contact(
    xp: wp.vec3,
    xs: wp.vec3,
    tool: ToolCollider,
    tip0: wp.vec3,
    axis0: wp.vec3,
    tip1: wp.vec3,
    axis1: wp.vec3,
    radius: float,
    p: int,
):
    """Particle p at xp (xs at the substep start) vs the comb capsule moving from (tip0, axis0) to (tip1, axis1)
    over the substep. Returns (corrected position, contact normal, nearest core point, hit). A particle
    still within its slack of xs (`tool_slack`) cannot touch it.

    Continuous: the substep-start position is carried along with the tool into its end pose, so the relative
    path is a segment in the tool's end frame. A particle that ends inside, or whose relative path crossed
    the capsule, is put back on the surface on the side it came from.
    """
    zero = wp.vec3(0.0, 0.0, 0.0)
    if wp.length(xp - xs) < tool.slack[p]:
        return xp, zero, zero, False
    reach = tool.radius + radius
    start_rel = tip1 + rotate_between(xs - tip0, axis0, axis1)
    c1 = closest_on_segment(xp, tip1, axis1, tool.length)
    c0 = closest_on_segment(start_rel, tip1, axis1, tool.length)
    d1 = xp - c1
    d0 = start_rel - c0
    dist1 = wp.length(d1)
    dist0 = wp.length(d0)
    n = zero
    if dist1 < reach:
        if dist0 > EPS and (wp.dot(d0, d1) < 0.0 or dist1 < EPS):
            n = d0 / dist0
        elif dist1 > EPS:
            n = d1 / dist1
        else:
            return xp, zero, c1, False
    else:
        if dist0 < reach:
            return xp, zero, c1, False
        st = segment_segment_params(start_rel, xp, tip1, tip1 + axis1 * tool.length)
        on_path = start_rel + (xp - start_rel) * st[0]
        on_core = tip1 + axis1 * (tool.length * st[1])
        if wp.length(on_path - on_core) >= reach:
            return xp, zero, c1, False
        n = d0 / dist0  # tunnelled through within the substep: back to the start side
    return c1 + n * reach, n, c1, True


@wp.func
def tool_slack(
    xs: wp.vec3, tool: ToolCollider, tip0: wp.vec3, axis0: wp.vec3, tip1: wp.vec3, axis1: wp.vec3, radius: float
) -> float:
    """How far a particle may move from its substep-start position xs without `tool_contact` finding a hit
    (negative: no such guarantee). That test follows the path from xs carried along with the comb to the
    particle's position, in the comb's end frame; every point of it lies within max(carried distance, moved
    distance) of xs, so while both stay below xs's clearance from the end pose's capsule it cannot touch."""
    clear = wp.length(xs - closest_on_segment(xs, tip1, axis1, tool.length)) - (tool.radius + radius)
    carried = wp.length(tip1 + rotate_between(xs - tip0, axis0, axis1) - xs)
    if carried >= clear - SLACK_ROUNDING:
        return -1.0
    return clear - SLACK_ROUNDING


@wp.func
def comb_margin(xp: wp.vec3, xs: wp.vec3, slack: float) -> float:
    """A lower bound on how much farther than contact distance particle xp (xs at the substep start, its
    `tool_slack`) is from the comb's core in its end pose; negative: no bound. The core lies at least
    clear = slack + SLACK_ROUNDING beyond contact distance from xs, and xp is |xp - xs| nearer at most."""
    if slack < 0.0:
        return -1.0
    return slack - wp.length(xp - xs)


@wp.func
def segment_clear_of_comb(margin_i: float, margin_j: float, length: float) -> bool:
    """Whether a segment of this length whose end points have these `comb_margin`s cannot reach the comb's
    core: a point at fraction s of it is s * length from one end and (1 - s) * length from the other, so its
    distance from the core is at least the mean of the ends' distances minus half the length. The bound
    keeps 2 SLACK_ROUNDING of the margins for the rounding of this test."""
    return margin_i >= 0.0 and margin_j >= 0.0 and margin_i + margin_j > length


@wp.func
def tool_velocity(c: wp.vec3, tip0: wp.vec3, axis0: wp.vec3, tip1: wp.vec3, axis1: wp.vec3, inv_dt: float):
    """Velocity of the comb's core point c over the substep."""
    s_axial = wp.dot(c - tip1, axis1)
    return ((tip1 + axis1 * s_axial) - (tip0 + axis0 * s_axial)) * inv_dt


@wp.func
def collide_tool_particle(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    i: int,
    tool: ToolCollider,
    tip0: wp.vec3,
    axis0: wp.vec3,
    tip1: wp.vec3,
    axis1: wp.vec3,
    radius: float,
    inv_dt: float,
    rec: ContactRecord,
    p: int,
):
    """Vertex i of the strand (x, x_start) vs the comb; its contact is recorded at particle p."""
    xp = x[i]
    target, n, c, hit = tool_contact(xp, x_start[i], tool, tip0, axis0, tip1, axis1, radius, p)
    if hit:
        x[i] = target
        vel = tool_velocity(c, tip0, axis0, tip1, axis1, inv_dt)
        record_contact(rec, p, n, wp.length(target - xp), vel, tool.friction, CONTACT_TOOL)


@wp.func
def collide_tool_segment(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    i: int,
    j: int,
    tool: ToolCollider,
    tip: wp.vec3,
    axis: wp.vec3,
    radius: float,
) -> bool:
    """Strand segment (i, j) vs the comb's core segment, so the comb cannot slip between two vertices.
    Returns whether it corrected the segment."""
    if inv_mass[i] == 0.0 or inv_mass[j] == 0.0:
        # Moving only the free end to push the segment's point at fraction s takes depth / s there: near a
        # pinned end an unbounded lever (the particle test still keeps the free end off the comb).
        return False
    a = x[i]
    b = x[j]
    st = segment_segment_params(a, b, tip, tip + axis * tool.length)
    s = st[0]
    if s <= 0.0 or s >= 1.0:
        return False  # an end point: the particle contact handles it
    on_seg = a + (b - a) * s
    on_core = tip + axis * (tool.length * st[1])
    d = on_seg - on_core
    dist = wp.length(d)
    reach = tool.radius + radius
    if dist >= reach or dist < EPS:
        return False
    n = d / dist
    wi = inv_mass[i] * (1.0 - s)
    wj = inv_mass[j] * s
    lam = (reach - dist) / (wi * (1.0 - s) + wj * s)  # > 0: both ends free, 0 < s < 1
    x[i] = a + n * (wi * lam)
    x[j] = b + n * (wj * lam)
    return True
