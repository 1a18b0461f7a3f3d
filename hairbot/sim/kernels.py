"""Warp kernels of the XPBD strand solver. They run unchanged on "cpu" and "cuda:N".

Layout: every array is flat over particles p = g * N + i, where g = w * S + s is the global strand index
(world w, strand s) and i the vertex along the strand (i = 0 is the root). Rest data is per particle so the
worlds of a batch may hold different hairstyles with the same (S, N).

Internal constraints (stretch, bending, twist) and head/comb contacts run as coloured Gauss-Seidel phases,
deterministic without atomics. One thread block per strand runs every phase of a substep in one launch,
with block barriers between phases, on the strand's state held in shared memory (`solve_strands`): a first
version swept each strand in one thread and was latency-bound on an H100 at 2K threads (6.7 steps/s at paper
scale); a second launched one kernel per phase, ~1,100 launches a step at the paper's iteration counts; a
third ran the block's phases on global memory (130 steps/s, BENCHMARKS.md) and waited on its round trips
between phases. After the iterations a per-strand follow-the-leader sweep makes strands exactly inextensible
and settles contact priorities. Inter-strand contacts (`hairbot.sim.contacts`) run once per substep,
Jacobi-style, on particles sorted by cell. Strands that came to rest sleep (skip the solve) until something
can touch them (`prepare_solve`): while the comb works one region, most of the hair rests.
"""

# No `from __future__ import annotations`: the tile annotations of `solve_strands` name its closure's
# vertex count, which string annotations could not resolve.
import functools

import warp as wp

EPS = 1.0e-9


# -------------------------------------------------------------------------------------------------- helpers
@wp.func
def pose_lerp(a: wp.transform, b: wp.transform, t: float) -> wp.transform:
    pa = wp.transform_get_translation(a)
    pb = wp.transform_get_translation(b)
    q = wp.quat_slerp(wp.transform_get_rotation(a), wp.transform_get_rotation(b), t)
    return wp.transform(pa + (pb - pa) * t, q)


@wp.func
def rotate_between(v: wp.vec3, a: wp.vec3, b: wp.vec3) -> wp.vec3:
    """Rotate v by the shortest rotation taking unit a onto unit b (Rodrigues; a == -b is left unrotated)."""
    k = wp.cross(a, b)
    c = wp.dot(a, b)
    if c < -0.999999:
        return v
    return v * c + wp.cross(k, v) + k * (wp.dot(k, v) / (1.0 + c))


@wp.func
def is_finite3(v: wp.vec3) -> bool:
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def lerp_axis(a: wp.vec3, b: wp.vec3, t: float) -> wp.vec3:
    m = a + (b - a) * t
    n = wp.length(m)
    if n < EPS:
        return b
    return m / n


@wp.func
def closest_on_segment(p: wp.vec3, a: wp.vec3, axis: wp.vec3, length: float) -> wp.vec3:
    return a + axis * wp.clamp(wp.dot(p - a, axis), 0.0, length)


@wp.func
def segment_segment_params(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3) -> wp.vec2:
    """Parameters (s, t) of the closest points p1 + s (q1 - p1), p2 + t (q2 - p2) (Ericson 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = float(0.0)
    t = float(0.0)
    if a <= EPS and e <= EPS:
        return wp.vec2(0.0, 0.0)
    if a <= EPS:
        t = wp.clamp(f / e, 0.0, 1.0)
        return wp.vec2(0.0, t)
    c = wp.dot(d1, r)
    if e <= EPS:
        s = wp.clamp(-c / a, 0.0, 1.0)
        return wp.vec2(s, 0.0)
    b = wp.dot(d1, d2)
    denom = a * e - b * b
    if denom > EPS:
        s = wp.clamp((b * f - c * e) / denom, 0.0, 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = wp.clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = wp.clamp((b - c) / a, 0.0, 1.0)
    return wp.vec2(s, t)


@wp.func
def sdf_sample(sdf: wp.array3d(dtype=float), origin: wp.vec3, inv_voxel: float, p: wp.vec3) -> wp.vec4:
    """Trilinear value and gradient (x, y, z, value) of the head's signed distance grid at p (head frame).
    Outside the grid the value is a large positive distance."""
    g = (p - origin) * inv_voxel
    nx = sdf.shape[0]
    ny = sdf.shape[1]
    nz = sdf.shape[2]
    # Written as "inside" tests so that a non-finite point (every comparison false) also counts as outside.
    inside_x = g[0] >= 0.0 and g[0] <= float(nx - 1)
    inside_y = g[1] >= 0.0 and g[1] <= float(ny - 1)
    inside_z = g[2] >= 0.0 and g[2] <= float(nz - 1)
    if not (inside_x and inside_y and inside_z):
        return wp.vec4(0.0, 0.0, 0.0, 1.0e3)
    i = wp.min(int(g[0]), nx - 2)
    j = wp.min(int(g[1]), ny - 2)
    k = wp.min(int(g[2]), nz - 2)
    fx = g[0] - float(i)
    fy = g[1] - float(j)
    fz = g[2] - float(k)
    c000 = sdf[i, j, k]
    c100 = sdf[i + 1, j, k]
    c010 = sdf[i, j + 1, k]
    c110 = sdf[i + 1, j + 1, k]
    c001 = sdf[i, j, k + 1]
    c101 = sdf[i + 1, j, k + 1]
    c011 = sdf[i, j + 1, k + 1]
    c111 = sdf[i + 1, j + 1, k + 1]
    c00 = c000 + (c100 - c000) * fx
    c10 = c010 + (c110 - c010) * fx
    c01 = c001 + (c101 - c001) * fx
    c11 = c011 + (c111 - c011) * fx
    c0 = c00 + (c10 - c00) * fy
    c1 = c01 + (c11 - c01) * fy
    value = c0 + (c1 - c0) * fz
    gx0 = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * fy
    gx1 = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * fy
    gx = gx0 + (gx1 - gx0) * fz
    gy = (c10 - c00) + ((c11 - c01) - (c10 - c00)) * fz
    gz = c1 - c0
    return wp.vec4(gx * inv_voxel, gy * inv_voxel, gz * inv_voxel, value)


# ------------------------------------------------------------------------------------------- constraints
@wp.func
def project_distance(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    i: int,
    j: int,
    rest: float,
    lam: wp.array(dtype=float),
    li: int,
    alpha: float,
    relax: float,
):
    """XPBD distance constraint C = |x_i - x_j| - rest."""
    wi = inv_mass[i]
    wj = inv_mass[j]
    d = x[i] - x[j]
    length = wp.length(d)
    if length < EPS or wi + wj <= 0.0:
        return
    n = d / length
    c = length - rest
    dl = (-c - alpha * lam[li]) / (wi + wj + alpha) * relax
    lam[li] = lam[li] + dl
    x[i] = x[i] + n * (wi * dl)
    x[j] = x[j] - n * (wj * dl)


@wp.func
def at_length(prev: wp.vec3, cur: wp.vec3, rest: float) -> wp.vec3:
    """Follow the leader: cur moved to distance `rest` from prev, along their current direction."""
    d = cur - prev
    length = wp.length(d)
    if length > EPS:
        return prev + d * (rest / length)
    return cur


@wp.func
def project_angle(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    ia: int,
    ij: int,
    ib: int,
    rest: float,
    lam: wp.array(dtype=float),
    li: int,
    alpha: float,
    relax: float,
):
    """XPBD angle constraint C = theta(x_a, x_j, x_b) - rest, theta the angle at x_j (pi = straight).

    Bending uses (i-1, i, i+1); the paper's twist approximation uses the same constraint on (i-k, i, i+k).
    d theta / d x_a = -(w_hat - cos u_hat) / (|u| sin): finite even near straight; at exactly straight the
    bending direction is undefined and the (zero-violation) constraint is skipped.
    """
    wa = inv_mass[ia]
    wj = inv_mass[ij]
    wb = inv_mass[ib]
    u = x[ia] - x[ij]
    v = x[ib] - x[ij]
    lu = wp.length(u)
    lv = wp.length(v)
    if lu < EPS or lv < EPS:
        return
    uh = u / lu
    vh = v / lv
    cos_t = wp.dot(uh, vh)
    sin_t = wp.length(wp.cross(uh, vh))
    if sin_t < 1.0e-6:
        return
    theta = wp.atan2(sin_t, cos_t)
    ga = -(vh - uh * cos_t) / (sin_t * lu)
    gb = -(uh - vh * cos_t) / (sin_t * lv)
    gj = -(ga + gb)
    denom = wa * wp.dot(ga, ga) + wb * wp.dot(gb, gb) + wj * wp.dot(gj, gj) + alpha
    if denom <= 0.0:
        return
    dl = (-(theta - rest) - alpha * lam[li]) / denom * relax
    lam[li] = lam[li] + dl
    x[ia] = x[ia] + ga * (wa * dl)
    x[ib] = x[ib] + gb * (wb * dl)
    x[ij] = x[ij] + gj * (wj * dl)


# -------------------------------------------------------------------------------------------- contacts
@wp.struct
class HeadCollider:
    sdf: wp.array3d(dtype=float)
    margin: wp.array(dtype=float)  # per particle: contact distance to the head, m (see HairSolver)
    slack: wp.array(dtype=float)  # per particle, this substep: how far it may move from x_start untouched, m
    lipschitz: float  # bound on the sampled distance's gradient norm (sqrt(3) x the grid's steepest step)
    boundary_clearance: float  # least distance on the grid's boundary (points outside are at least this far)
    origin: wp.vec3
    inv_voxel: float
    friction: float


@wp.struct
class ToolCollider:
    radius: float
    length: float
    friction: float
    slack: wp.array(dtype=float)  # per particle, this substep: how far it may move from x_start untouched, m
    touches: wp.array(dtype=int)  # per particle: 0 where the comb passes over it (root hair, see HairSolver)


@wp.struct
class ContactRecord:
    """Per-particle contact state of the current substep, read by the friction in the velocity update."""

    normal: wp.array(dtype=wp.vec3)
    depth: wp.array(dtype=float)  # summed normal correction this substep, m
    velocity: wp.array(dtype=wp.vec3)  # collider velocity at the contact, m/s
    friction: wp.array(dtype=float)
    kind: wp.array(dtype=int)  # CONTACT_HEAD or CONTACT_TOOL: the last collider touched


HEAD_ROUNDS = wp.constant(12)
"""Rounds of `follow_the_leader`'s head / rest-length alternation. Most vertices settle in one or two; where a
strand lies along the scalp, the trilinear field's gradient is off the surface normal and the pushes undershoot:
with 4 rounds a dataset stroke left segments 19-23 % short there (a CPU replay of an H100 dataset world: its
states' largest stretch 1.9 / 19.0 %, now 0.01 / 0.24 %)."""
SLACK_ROUNDING = wp.constant(1.0e-5)  # m, covers float32 rounding of the distances a slack skips
CONTACT_HEAD = wp.constant(1)
CONTACT_TOOL = wp.constant(2)


@wp.func
def record_contact(rec: ContactRecord, p: int, n: wp.vec3, depth: float, vel: wp.vec3, mu: float, kind: int):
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
    the scalp, so most contact checks of the 20 iterations end here instead of in 8 grid reads."""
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
def tool_slack(xs: wp.vec3, tool: ToolCollider, tip0: wp.vec3, axis0: wp.vec3, tip1: wp.vec3, axis1: wp.vec3,
               radius: float) -> float:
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
        # pinned end a lever that flung strands (the particle test still keeps the free end off the comb).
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


# -------------------------------------------------------------------------------------------- kernels
@wp.kernel
def integrate(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rest_head: wp.array(dtype=wp.vec3),
    gravity_on: wp.array(dtype=int),
    paused: wp.array(dtype=int),
    head_pose0: wp.array(dtype=wp.transform),
    head_pose1: wp.array(dtype=wp.transform),
    contact_depth: wp.array(dtype=float),
    gravity: wp.array(dtype=wp.vec3),
    damping: float,
    dt: float,
    alpha: float,
    num_vertices: int,
    strands_per_world: int,
):
    """Predict positions (damped velocity plus scheduled gravity); pinned particles (zero inverse mass: the
    root, and the clamped first segment) follow the moving head. A paused world's particles stay where they
    are (so none of them moves, queries contacts or wakes a strand) and keep their velocities."""
    p = wp.tid()
    g = p // num_vertices
    w = g // strands_per_world
    x_start[p] = x[p]
    contact_depth[p] = 0.0
    if paused[w] != 0:
        return
    if inv_mass[p] == 0.0:
        pose = pose_lerp(head_pose0[w], head_pose1[w], alpha)
        x[p] = wp.transform_point(pose, rest_head[p])
        return
    vel = v[p] * damping + gravity[w] * (dt * float(gravity_on[g]))
    v[p] = vel
    x[p] = x[p] + vel * dt


@wp.struct
class SubstepPoses:
    """Per-world collider poses of the current substep (interpolated across the step)."""

    head: wp.array(dtype=wp.transform)  # at the substep's end
    head_prev: wp.array(dtype=wp.transform)  # at its start
    tip0: wp.array(dtype=wp.vec3)
    axis0: wp.array(dtype=wp.vec3)
    tip1: wp.array(dtype=wp.vec3)
    axis1: wp.array(dtype=wp.vec3)


@wp.kernel
def world_to_solver(
    solver_from_world: wp.array(dtype=wp.transform),
    tip_world: wp.array(dtype=wp.vec3),
    axis_world: wp.array(dtype=wp.vec3),
    tip: wp.array(dtype=wp.vec3),
    axis: wp.array(dtype=wp.vec3),
):
    """Comb poses from the world frame into each world's solver frame."""
    w = wp.tid()
    tip[w] = wp.transform_point(solver_from_world[w], tip_world[w])
    axis[w] = wp.transform_vector(solver_from_world[w], axis_world[w])


@wp.kernel
def interpolate_poses(
    head_pose0: wp.array(dtype=wp.transform),
    head_pose1: wp.array(dtype=wp.transform),
    tool_tip0: wp.array(dtype=wp.vec3),
    tool_axis0: wp.array(dtype=wp.vec3),
    tool_tip1: wp.array(dtype=wp.vec3),
    tool_axis1: wp.array(dtype=wp.vec3),
    alpha0: float,
    alpha1: float,
    out: SubstepPoses,
):
    w = wp.tid()
    out.head[w] = pose_lerp(head_pose0[w], head_pose1[w], alpha1)
    out.head_prev[w] = pose_lerp(head_pose0[w], head_pose1[w], alpha0)
    out.tip0[w] = tool_tip0[w] + (tool_tip1[w] - tool_tip0[w]) * alpha0
    out.tip1[w] = tool_tip0[w] + (tool_tip1[w] - tool_tip0[w]) * alpha1
    out.axis0[w] = lerp_axis(tool_axis0[w], tool_axis1[w], alpha0)
    out.axis1[w] = lerp_axis(tool_axis0[w], tool_axis1[w], alpha1)


@wp.kernel
def prepare_solve(
    x_start: wp.array(dtype=wp.vec3),
    gravity_on: wp.array(dtype=int),
    paused: wp.array(dtype=int),
    tool: ToolCollider,
    tool_active: wp.array(dtype=int),
    head_pose0: wp.array(dtype=wp.transform),
    head_pose1: wp.array(dtype=wp.transform),
    poses: SubstepPoses,
    radius: float,
    awake: wp.array(dtype=int),
    num_vertices: int,
    strands_per_world: int,
):
    """Each particle's comb slack for this substep, and the strands something may touch: awake (reset to 0
    before) marks a strand whose gravity is on, whose head moves this step, or one of whose particles the
    comb could reach without moving (its comb slack is under half its longer segment, so neither it nor a
    segment through it can touch the comb's core). Nothing in a paused world is awake."""
    p = wp.tid()
    g = p // num_vertices
    w = g // strands_per_world
    if paused[w] != 0:
        return
    i = p - g * num_vertices
    xs = x_start[p]
    touchable = gravity_on[g] != 0 or not (head_pose0[w] == head_pose1[w])  # (Warp has == only)
    if tool_active[w] != 0:
        slack = tool_slack(xs, tool, poses.tip0[w], poses.axis0[w], poses.tip1[w], poses.axis1[w], radius)
        tool.slack[p] = slack
        half_segment = float(0.0)
        if i > 0:
            half_segment = 0.5 * wp.length(xs - x_start[p - 1])
        if i < num_vertices - 1:
            half_segment = wp.max(half_segment, 0.5 * wp.length(x_start[p + 1] - xs))
        touchable = touchable or slack <= half_segment
    if touchable:
        awake[g] = 1


# ------------------------------------------------------------------------------ per-strand constraint solve
# Everything between the inter-strand contacts and the velocity update touches one strand only, so one
# thread block per strand runs all of it in a single launch: the constraint iterations as coloured
# Gauss-Seidel phases separated by block barriers, then the follow-the-leader sweep, then the velocity update.
# No two constraints of a phase share a particle (deterministic without atomics):
# stretch (i, i+1): colour i % 2; angle (i-k, i, i+k): colour (i // k) % 3; comb-segment (i, i+1): i % 2.
# Lane l of a block handles vertices l, l + lanes, ...; on the CPU a block is one thread (lanes = 1), which
# sweeps the phases in the same order, so both devices compute the same Gauss-Seidel iteration.
#
# The block keeps its strand's state in shared memory for the whole substep (positions, substep-start
# positions, inverse masses, rest data, multipliers): each phase reads what neighbouring lanes wrote in the
# previous one, and through global memory every one of the ~220 phases of a substep waited on those round
# trips (~7 us each on an H100 at paper scale). The phase functions index these strand-local arrays by
# vertex i; the contact record, velocities and head margins stay global, indexed by particle p = base + i.
@wp.func_native("WP_TILE_SYNC();")
def strand_barrier():
    """Barrier of the strand's thread block (__syncthreads on CUDA; a no-op for a one-thread CPU block)."""
    ...


STRAND_SHARED_FLOATS = 14
"""Floats per vertex of a strand's shared buffer: positions and substep-start positions (3 each), inverse
mass, three rest values, three multipliers, comb margin."""
SHARED_FLOAT_VIEW = "return wp::array_t<float>(t.data.ptr + first, n);"
SHARED_INT_VIEW = "return wp::array_t<int>(t.data.ptr + first, n);"
SHARED_VEC3_VIEW = "return wp::array_t<wp::vec3>(reinterpret_cast<wp::vec3*>(t.data.ptr + first), n);"
"""n elements of a shared float (int) tile's storage from element `first` on, as an array. Phases index the
strand's buffer (the contact pass its runs) through such views: a tile's own element assignment ends in a
block barrier, which lanes in divergent branches (contacts, early outs) must not reach (undefined behaviour in
CUDA)."""


@wp.struct
class StrandSolveParams:
    stretch_iterations: int
    bending_iterations: int
    twist_iterations: int
    alpha_stretch: float  # compliance / substep_dt^2
    alpha_bend: float
    alpha_twist: float
    relax: float
    radius: float
    dt: float  # substep
    inextensible: int  # run the follow-the-leader sweep (zero stretch compliance)
    slip_stretch: float
    mass_scale: float  # particle mass per unit inverse mass, for the comb's load
    rest_speed: float  # strands without gravity: slower particles stop
    max_speed: float  # no particle leaves a substep faster (0: no bound)
    sleep_at_rest: int  # skip the solve of strands at rest that nothing can touch


@wp.func
def stretch_phase(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rest_length: wp.array(dtype=float),
    lam: wp.array(dtype=float),
    alpha: float,
    relax: float,
    color: int,
    lane: int,
    lanes: int,
    num_vertices: int,
):
    for i in range(color + 2 * lane, num_vertices - 1, 2 * lanes):
        project_distance(x, inv_mass, i, i + 1, rest_length[i], lam, i, alpha, relax)


@wp.func
def angle_phase(
    x: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rest_angle: wp.array(dtype=float),
    lam: wp.array(dtype=float),
    gap: int,
    alpha: float,
    relax: float,
    color: int,
    lane: int,
    lanes: int,
    num_vertices: int,
):
    """Bending (gap 1) or twist (the strand's gap k) angle constraints of one colour: the centres i in
    [gap, N - gap) of the gap-long blocks i // gap = colour (mod 3). The colour's j-th constraint goes to lane
    j % lanes, so the lanes share the colour evenly (a lane striding over every centre and skipping the other
    colours' ones kept its warp busy for about three constraints' time per colour). A one-lane (CPU) block
    takes them in increasing i."""
    block = color
    if color == 0:
        block = 3  # block 0 holds no centre: i - gap would precede the root
    # Constraint j of the colour sits at offset j % gap of the colour's (j // gap)-th block; stepping j by
    # `lanes` steps the offset by lanes % gap and the block by 3 (lanes // gap), plus a carry.
    block += 3 * (lane // gap)
    offset = lane % gap
    block_step = 3 * (lanes // gap)
    offset_step = lanes % gap
    i = block * gap + offset
    while i < num_vertices - gap:
        project_angle(x, inv_mass, i - gap, i, i + gap, rest_angle[i], lam, i, alpha, relax)
        block += block_step
        offset += offset_step
        if offset >= gap:
            offset -= gap
            block += 3
        i = block * gap + offset


@wp.func
def follow_the_leader(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rest_length: wp.array(dtype=float),
    head: HeadCollider,
    tool: ToolCollider,
    active: bool,
    pose: wp.transform,
    pose_prev: wp.transform,
    tip0: wp.vec3,
    axis0: wp.vec3,
    tip1: wp.vec3,
    axis1: wp.vec3,
    rec: ContactRecord,
    radius: float,
    inv_dt: float,
    slip_stretch: float,
    base: int,
    num_vertices: int,
):
    """One sweep per strand and substep, after the iterations: follow-the-leader (Mueller et al. 2012) from
    the root puts every segment at its rest length (inextensible strands), moving only the child, with its
    contacts resolved on the way. After the iterations the corrections are small, so it adds little
    artificial damping.

    Where the contacts and the strand cannot all be met (a strand hooked by the comb and held by its root,
    or pinched between comb and scalp) the head comes first, then the strand's length, then the comb: past
    a relative length error of `slip_stretch` the strand slips past the comb (its compliant tip, in reality).
    """
    # The chain is carried in registers (prev, cur): each vertex is read and written once.
    prev = x[0]
    for i in range(1, num_vertices):
        p = base + i
        cur = x[i]
        if inv_mass[i] == 0.0:
            prev = cur
            continue
        rest = rest_length[i - 1]
        cur = at_length(prev, cur, rest)
        xs = x_start[i]
        if active and tool.touches[p] != 0:
            target, n, c, hit = tool_contact(cur, xs, tool, tip0, axis0, tip1, axis1, radius, p)
            if hit:
                vel = tool_velocity(c, tip0, axis0, tip1, axis1, inv_dt)
                record_contact(rec, p, n, wp.length(target - cur), vel, tool.friction, CONTACT_TOOL)
                cur = target
                hn, hd = head_contact(cur, xs, head, pose, p)
                if hd > 0.0:
                    record_contact(rec, p, hn, hd, head_velocity(cur, pose, pose_prev, inv_dt), head.friction,
                                   CONTACT_HEAD)
                    cur = cur + hn * hd
                if wp.abs(wp.length(cur - prev) - rest) > rest * slip_stretch:
                    cur = at_length(prev, cur, rest)
        # Alternating projections onto "outside the head" and "at rest length": near the surface they
        # converge to a point satisfying both (HEAD_ROUNDS at most); the head has the last word.
        for k in range(HEAD_ROUNDS):
            hn, hd = head_contact(cur, xs, head, pose, p)
            if hd <= 0.0:
                break
            record_contact(rec, p, hn, hd, head_velocity(cur, pose, pose_prev, inv_dt), head.friction, CONTACT_HEAD)
            cur = cur + hn * hd
            if k < HEAD_ROUNDS - 1:
                cur = at_length(prev, cur, rest)
        x[i] = cur
        prev = cur


@wp.func
def update_velocity(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rec: ContactRecord,
    tool_impulse: wp.array(dtype=wp.vec3),
    i: int,
    p: int,
    w: int,
    dt: float,
    mass_scale: float,
    rest_speed: float,
    max_speed: float,
    pose: wp.transform,
    pose_prev: wp.transform,
):
    """v = dx / dt, then Coulomb friction at contacts: the tangential velocity relative to the collider
    loses at most mu times the normal velocity change the contact caused; no bounce (restitution 0).
    Slower than rest_speed (only passed > 0 for strands without gravity), the particle stops; faster than
    max_speed relative to the head (> 0), it is slowed to that speed.

    The comb's load: for particles last touching it, the mass times the net correction along the contact
    normal (final position minus the unconstrained prediction, still in v), summed per world.
    Vertex i of the strand (x, x_start, inv_mass) is particle p of v and the contact record."""
    vel = (x[i] - x_start[i]) / dt
    depth = rec.depth[p]
    if depth > 0.0:
        n = rec.normal[p]
        if rec.kind[p] == CONTACT_TOOL and inv_mass[i] > 0.0:
            predicted = x_start[i] + v[p] * dt
            push = wp.dot(x[i] - predicted, n)
            if push > 0.0:
                wp.atomic_add(tool_impulse, w, n * (push * mass_scale / inv_mass[i]))
        vc = rec.velocity[p]
        vr = vel - vc
        vn = wp.min(wp.dot(vr, n), 0.0)
        vt = vr - n * wp.dot(vr, n)
        lt = wp.length(vt)
        if lt > EPS:
            vt = vt * wp.max(0.0, 1.0 - rec.friction[p] * depth / (dt * lt))
        vel = vc + n * vn + vt
    if wp.length(vel) < rest_speed:
        vel = wp.vec3(0.0, 0.0, 0.0)
    elif max_speed > 0.0:
        head_vel = head_velocity(x[i], pose, pose_prev, 1.0 / dt)
        relative = wp.length(vel - head_vel)
        if relative > max_speed:
            vel = head_vel + (vel - head_vel) * (max_speed / relative)
    v[p] = vel


@functools.cache
def solve_strands(num_vertices: int, fast_math: bool = False, max_registers: int | None = None,
                  split_sweep: bool = False) -> wp.Kernel:
    """The per-strand solve kernel for strands of `num_vertices` (tile shapes are compile-time constants).

    `fast_math` (the solver sets it on CUDA) compiles approximate division and square root: on an H100 it
    halved this kernel's time at paper scale (BENCHMARKS.md). The CPU keeps IEEE arithmetic, so its results
    stay reproducible to the bit across versions of this code. `max_registers` caps the CUDA registers per
    thread (None: the compiler's choice, 120 on sm_90 (NVRTC, N = 100), which allows 17 one-warp blocks per
    SM; a lower cap buys occupancy with spills to local memory: 96 -> 80 B, 80 -> 144 B, 64 -> 232 B per
    thread, most in the follow-the-leader sweep, which alone needs 14 registers more than the rest).
    `split_sweep`: the kernel ends after the iterations, writing the positions back and marking the strands it
    solved in `awake`; `sweep_strands` and `finish_strands` then run the sweep and the velocity update (the
    sweep, serial along a strand, on one lane of 32 here, gets a thread per strand there)."""
    N = num_vertices
    M = STRAND_SHARED_FLOATS * N

    @wp.func_native(SHARED_VEC3_VIEW)
    def vec3_view(t: wp.tile(dtype=float, shape=(M,)), first: int, n: int
                  ) -> wp.array(dtype=wp.vec3): ...

    @wp.func_native(SHARED_FLOAT_VIEW)
    def float_view(t: wp.tile(dtype=float, shape=(M,)), first: int, n: int
                   ) -> wp.array(dtype=float): ...

    @wp.kernel(module="unique", enable_backward=False, module_options={"fast_math": fast_math},
               cuda_max_registers=max_registers)
    def solve_strands(
        x: wp.array(dtype=wp.vec3),
        x_start: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        inv_mass: wp.array(dtype=float),
        rest_length: wp.array(dtype=float),
        rest_bend: wp.array(dtype=float),
        rest_twist: wp.array(dtype=float),
        gap_of_strand: wp.array(dtype=int),
        gravity_on: wp.array(dtype=int),
        paused: wp.array(dtype=int),
        head: HeadCollider,
        tool: ToolCollider,
        tool_active: wp.array(dtype=int),
        poses: SubstepPoses,
        rec: ContactRecord,
        tool_impulse: wp.array(dtype=wp.vec3),
        params: StrandSolveParams,
        resting: wp.array(dtype=int),
        awake: wp.array(dtype=int),
        strands_per_world: int,
        lanes: int,
    ):
        """One substep's constraint solve of strand g by the `lanes` threads of its block (launch dim
        (strands, lanes), block_dim = lanes): iterations of bending, twist, stretch, head/comb particle and
        comb-segment contacts; the follow-the-leader sweep; the velocity update with friction.

        A strand that came to rest (every particle stopped in its last solve) sleeps: it is skipped while
        nothing can touch it (`awake`, from `prepare_solve` and the inter-strand contacts). Its positions then
        equal their substep start and its velocities stay zero. A paused world's strands are skipped (their
        velocities kept)."""
        g, lane = wp.tid()
        w = g // strands_per_world
        if paused[w] != 0 or (params.sleep_at_rest != 0 and resting[g] != 0 and awake[g] == 0):
            return  # the whole block: g is the block's strand
        base = g * N
        # "_s": the strand's copy in shared memory, indexed by vertex, all in one zeroed buffer (one base
        # address for every view). Only the positions go back.
        shared = wp.tile_zeros(shape=(M,), dtype=float, storage="shared")
        x_s = vec3_view(shared, 0, N)
        x_start_s = vec3_view(shared, 3 * N, N)
        inv_mass_s = float_view(shared, 6 * N, N)
        rest_length_s = float_view(shared, 7 * N, N)
        rest_bend_s = float_view(shared, 8 * N, N)
        rest_twist_s = float_view(shared, 9 * N, N)
        # The multipliers live one substep: they start at zero and never leave the block.
        lam_stretch = float_view(shared, 10 * N, N)
        lam_bend = float_view(shared, 11 * N, N)
        lam_twist = float_view(shared, 12 * N, N)
        # Each vertex's `comb_margin` after its particle contacts: segments whose ends are clear skip the
        # segment test (most of a moving strand is centimetres from the comb).
        margin_s = float_view(shared, 13 * N, N)
        for i in range(lane, N, lanes):
            x_s[i] = x[base + i]
            x_start_s[i] = x_start[base + i]
            inv_mass_s[i] = inv_mass[base + i]
            rest_length_s[i] = rest_length[base + i]
            rest_bend_s[i] = rest_bend[base + i]
            rest_twist_s[i] = rest_twist[base + i]
        active = tool_active[w] != 0
        gap = gap_of_strand[g]
        inv_dt = 1.0 / params.dt
        pose = poses.head[w]
        pose_prev = poses.head_prev[w]
        tip0 = poses.tip0[w]
        axis0 = poses.axis0[w]
        tip1 = poses.tip1[w]
        axis1 = poses.axis1[w]
        if lane == 0:
            resting[g] = int(params.sleep_at_rest != 0 and gravity_on[g] == 0)  # until a particle keeps moving
            if wp.static(split_sweep):
                awake[g] = 1  # solved: the split sweep and velocity update take it
        for i in range(lane, N, lanes):  # here, not in prepare_solve: sleeping strands need no head slack
            head.slack[base + i] = head_slack(x_start_s[i], head, pose, base + i)
        strand_barrier()  # lane 0's resting flag before any lane clears it; all slacks before follow-the-leader
        iterations = wp.max(params.stretch_iterations, wp.max(params.bending_iterations, params.twist_iterations))
        for it in range(iterations):
            if it < params.bending_iterations:
                for color in range(3):
                    angle_phase(x_s, inv_mass_s, rest_bend_s, lam_bend, 1, params.alpha_bend, params.relax, color,
                                lane, lanes, N)
                    strand_barrier()
            if it < params.twist_iterations:
                for color in range(3):
                    angle_phase(x_s, inv_mass_s, rest_twist_s, lam_twist, gap, params.alpha_twist, params.relax,
                                color, lane, lanes, N)
                    strand_barrier()
            if it < params.stretch_iterations:  # last: the strand leaves each iteration near its length
                for color in range(2):
                    stretch_phase(x_s, inv_mass_s, rest_length_s, lam_stretch, params.alpha_stretch, params.relax,
                                  color, lane, lanes, N)
                    strand_barrier()
            for i in range(lane, N, lanes):  # head and comb contacts of every free particle
                p = base + i
                if inv_mass_s[i] != 0.0:
                    collide_head(x_s, x_start_s, i, head, pose, pose_prev, inv_dt, rec, p)
                    if active and tool.touches[p] != 0:
                        collide_tool_particle(x_s, x_start_s, i, tool, tip0, axis0, tip1, axis1, params.radius,
                                              inv_dt, rec, p)
                if active:
                    margin_s[i] = comb_margin(x_s[i], x_start_s[i], tool.slack[p])
            strand_barrier()
            if active:  # strand segments against the comb's core, so the comb cannot pass between two vertices
                for color in range(2):
                    for i in range(color + 2 * lane, N - 1, 2 * lanes):
                        if tool.touches[base + i + 1] != 0 and not segment_clear_of_comb(
                                margin_s[i], margin_s[i + 1], wp.length(x_s[i + 1] - x_s[i])):
                            if collide_tool_segment(x_s, inv_mass_s, i, i + 1, tool, tip1, axis1, params.radius):
                                margin_s[i] = -1.0  # moved: the next colour's segments through them test
                                margin_s[i + 1] = -1.0
                    strand_barrier()
        if wp.static(split_sweep):
            for i in range(lane, N, lanes):
                x[base + i] = x_s[i]
            return
        if params.inextensible != 0:
            if lane == 0:
                follow_the_leader(x_s, x_start_s, inv_mass_s, rest_length_s, head, tool, active, pose, pose_prev,
                                  tip0, axis0, tip1, axis1, rec, params.radius, inv_dt, params.slip_stretch, base,
                                  N)
            strand_barrier()
        rest_speed = strand_rest_speed(params, gravity_on[g])
        for i in range(lane, N, lanes):
            update_velocity(x_s, x_start_s, v, inv_mass_s, rec, tool_impulse, i, base + i, w, params.dt,
                            params.mass_scale, rest_speed, params.max_speed, pose, pose_prev)
            if not (v[base + i] == wp.vec3(0.0, 0.0, 0.0)):
                resting[g] = 0
            x[base + i] = x_s[i]

    return solve_strands


@wp.func
def strand_rest_speed(params: StrandSolveParams, gravity_on: int) -> float:
    """Below this speed a particle stops: strands with gravity never do."""
    if gravity_on != 0:
        return 0.0
    return params.rest_speed


@wp.kernel(enable_backward=False)
def sweep_strands(
    x: wp.array2d(dtype=wp.vec3),
    x_start: wp.array2d(dtype=wp.vec3),
    inv_mass: wp.array2d(dtype=float),
    rest_length: wp.array2d(dtype=float),
    head: HeadCollider,
    tool: ToolCollider,
    tool_active: wp.array(dtype=int),
    poses: SubstepPoses,
    rec: ContactRecord,
    params: StrandSolveParams,
    paused: wp.array(dtype=int),
    awake: wp.array(dtype=int),
    strands_per_world: int,
):
    """`follow_the_leader` of each strand the split solve solved (`solve_strands(split_sweep=True)`), one
    thread per strand over its rows of the particle arrays [strands, N]."""
    g = wp.tid()
    w = g // strands_per_world
    if paused[w] != 0 or awake[g] == 0:
        return
    N = x.shape[1]
    follow_the_leader(x[g], x_start[g], inv_mass[g], rest_length[g], head, tool, tool_active[w] != 0,
                      poses.head[w], poses.head_prev[w], poses.tip0[w], poses.axis0[w], poses.tip1[w], poses.axis1[w],
                      rec, params.radius, 1.0 / params.dt, params.slip_stretch, g * N, N)


@wp.kernel(enable_backward=False)
def finish_strands(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rec: ContactRecord,
    tool_impulse: wp.array(dtype=wp.vec3),
    gravity_on: wp.array(dtype=int),
    poses: SubstepPoses,
    params: StrandSolveParams,
    paused: wp.array(dtype=int),
    awake: wp.array(dtype=int),
    resting: wp.array(dtype=int),
    num_vertices: int,
    strands_per_world: int,
):
    """The velocity update of each particle of a strand the split solve solved; a particle still moving
    keeps its strand awake (`resting`)."""
    p = wp.tid()
    g = p // num_vertices
    w = g // strands_per_world
    if paused[w] != 0 or awake[g] == 0:
        return
    update_velocity(x, x_start, v, inv_mass, rec, tool_impulse, p, p, w, params.dt, params.mass_scale,
                    strand_rest_speed(params, gravity_on[g]), params.max_speed, poses.head[w], poses.head_prev[w])
    if not (v[p] == wp.vec3(0.0, 0.0, 0.0)):
        resting[g] = 0


@wp.kernel
def schedule_gravity(
    x: wp.array(dtype=wp.vec3),
    rest_head: wp.array(dtype=wp.vec3),
    head_pose: wp.array(dtype=wp.transform),
    gravity_on: wp.array(dtype=int),
    paused: wp.array(dtype=int),
    threshold: float,
    num_vertices: int,
    strands_per_world: int,
):
    """Turn gravity on for a strand once any of its particles left its rest place by more than threshold."""
    g = wp.tid()
    if gravity_on[g] != 0 or paused[g // strands_per_world] != 0:
        return
    inv = wp.transform_inverse(head_pose[g // strands_per_world])
    base = g * num_vertices
    for i in range(1, num_vertices):
        if wp.length(wp.transform_point(inv, x[base + i]) - rest_head[base + i]) > threshold:
            gravity_on[g] = 1
            return


@wp.kernel
def find_divergence(
    x: wp.array(dtype=wp.vec3),
    head_pose: wp.array(dtype=wp.transform),
    limit: float,
    particles_per_world: int,
    diverged: wp.array(dtype=int),
):
    """Flag worlds holding a non-finite particle or one farther than `limit` from its head."""
    p = wp.tid()
    w = p // particles_per_world
    xp = x[p]
    bad = not is_finite3(xp)
    if not bad:
        bad = wp.length(xp - wp.transform_get_translation(head_pose[w])) > limit
    if bad:
        wp.atomic_max(diverged, w, 1)
