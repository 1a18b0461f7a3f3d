"""The kernels of a substep around the strand solve, and its velocity update: interpolated collider poses,
the prediction, which strands something may touch, gravity scheduling and the divergence check. Positions
in m, velocities in m/s, times in s.
"""

import warp as wp

from hairbot.sim.kernels.colliders import CONTACT_TOOL, ContactRecord, ToolCollider, head_velocity, tool_slack
from hairbot.sim.kernels.geometry import EPS, is_finite3, lerp_axis, pose_lerp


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
    """Each world's head and comb poses at a substep's start and end, alpha0 and alpha1 of the way through
    the step (head slerped, comb tip lerped, comb axis normalised-lerped)."""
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


@wp.func
def update_velocity(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rec: ContactRecord,
    tool_impulse: wp.array(dtype=wp.vec3),
    speed_capped: wp.array(dtype=int),
    i: int,
    p: int,
    w: int,
    dt: float,
    mass_scale: float,
    rest_speed: float,
    max_speed: float,
    pose: wp.transform,
    pose_prev: wp.transform,
    correction: wp.vec3,
):
    """v = dx / dt plus `correction` (m/s: the follow-the-leader sweep's, `ftl_velocity`), then Coulomb
    friction at contacts: the tangential velocity relative to the collider loses at most mu times the normal
    velocity change the contact caused; no bounce (restitution 0).
    Slower than rest_speed (only passed > 0 for strands without gravity), the particle stops; faster than
    max_speed relative to the head (> 0), it is slowed to that speed and flagged in `speed_capped[p]`.

    The comb's load: for particles last touching it, the mass times the net correction along the contact
    normal (final position minus the unconstrained prediction, still in v), summed per world.
    Vertex i of the strand (x, x_start, inv_mass) is particle p of v and the contact record."""
    vel = (x[i] - x_start[i]) / dt + correction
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
            speed_capped[p] = 1
    v[p] = vel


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
