"""Warp kernels of the `physical` preset: Cosserat strands solved directly, one strand per thread.

Each strand is a chain of N vertices (positions) and N - 1 segments (orientations q_j, the material frames
of `hairbot.sim.physical.frames`). Its constraints, per substep, are XPBD constraints (Macklin et al. 2016)
with compliances from the strand's `Material`:

- stretch-shear of segment j: C_s = (x_{j+1} - x_j) / l_j - d3(q_j), 3 rows, world frame;
- bend-twist of joint j: C_b = (2 / l_bar_j) Im(q_j^* q_{j+1}) - Omega0_j, 3 rows, segment j's frame
  (l_bar_j: `hairbot.sim.material.joint_lengths`).

Ordering the multipliers as blocks k = (s_k, b_k) of six makes the system (J W J^T + alpha~) dlambda = rhs
block-tridiagonal: block k couples only to k - 1 and k + 1 (through x_{k+1} and q_{k+1}). `solve_rods`
factors it with the block Thomas algorithm in O(N) per strand each Newton iteration (the direct
position-based solver for stiff rods of Deul et al. 2018, on a chain), so the stiffness a material gives
does not depend on an iteration count: the iterations only re-linearise, and stop once the constraint
residual is under the tolerance. Damping is Kelvin-Voigt per constraint family (Macklin et al.'s gamma =
tau / h). Head and comb contacts follow the solve as particle projections, as in the XPBD strands; a
strand they moved is solved again with those vertices held on their contacts (`solve_rods`).

Positions in the kernels are relative to each strand's rest root (`anchor`), so float32 keeps ~1e-8 m
resolution within a strand however far it is from the solver frame's origin; the absolute copies
`x_abs` / `x_start_abs` feed the colliders, the contact grid and the outputs. Lengths m, times s.
"""

import warp as wp

from hairbot.sim.kernels.colliders import (
    CONTACT_TOOL,
    ContactRecord,
    HeadCollider,
    ToolCollider,
    collide_head,
    collide_tool_particle,
    head_slack,
)
from hairbot.sim.kernels.geometry import pose_lerp
from hairbot.sim.kernels.step import SubstepPoses, update_velocity

mat66 = wp.types.matrix(shape=(6, 6), dtype=wp.float32)
vec6 = wp.types.vector(length=6, dtype=wp.float32)


@wp.struct
class RodParams:
    """Constants of the direct rod solve, from the `SimConfig`."""

    iterations: int  # most Newton iterations per substep
    tolerance: float  # stop once every residual is below: strain (stretch-shear), rad (bend-twist)
    dt: float  # substep, s
    damping: float  # fraction of its velocity a particle keeps per substep (SimConfig.damping)
    radius: float  # particle radius for the comb, m
    rest_speed: float  # m/s; particles of strands without gravity slower than this stop


@wp.struct
class RodArrays:
    """Per-strand rod state and constants, [strands, N] (segment and joint j at column j)."""

    x: wp.array2d(dtype=wp.vec3)  # m, relative to the strand's anchor
    x_start: wp.array2d(dtype=wp.vec3)  # m, relative, at the substep start
    rest_rel: wp.array2d(dtype=wp.vec3)  # m, rest positions relative to the anchor (head frame)
    anchor: wp.array(dtype=wp.vec3)  # [strands] m, rest root in the solver frame
    inv_mass: wp.array2d(dtype=float)  # 1/kg, 0 for pinned vertices
    rest_length: wp.array2d(dtype=float)  # m
    joint_length: wp.array2d(dtype=float)  # m, strand length joint j stands for (`material.joint_lengths`)
    q: wp.array2d(dtype=wp.quat)  # segment frames
    q_start: wp.array2d(dtype=wp.quat)
    q_rest: wp.array2d(dtype=wp.quat)  # head frame, for pinned segments
    omega: wp.array2d(dtype=wp.vec3)  # rad/s, world (solver) frame
    inv_inertia: wp.array2d(dtype=wp.vec3)  # 1/(kg m^2), principal, material frame; 0: pinned segment
    darboux: wp.array2d(dtype=wp.vec3)  # 1/m, rest Darboux vector of joint j, segment j's frame
    stretch_compliance: wp.array2d(dtype=wp.vec3)  # 1/N per (d1, d2, d3) row
    bend_compliance: wp.array2d(dtype=wp.vec3)  # 1/(N m^2) per (d1, d2, d3) row
    damping: wp.array(dtype=wp.vec2)  # [strands] s: stretch-shear, bend-twist retardation times
    lam_s: wp.array2d(dtype=wp.vec3)  # multipliers of this substep
    lam_b: wp.array2d(dtype=wp.vec3)
    c0_s: wp.array2d(dtype=wp.vec3)  # constraint values at the substep start (for damping)
    c0_b: wp.array2d(dtype=wp.vec3)
    d_inv: wp.array2d(dtype=mat66)  # block Thomas scratch: inverse pivots
    upper: wp.array2d(dtype=mat66)  # coupling of block k to k + 1
    y: wp.array2d(dtype=vec6)  # forward-eliminated right-hand sides, then the solution
    residual: wp.array(dtype=float)  # [strands] largest residual after the last iteration
    iterations_used: wp.array(dtype=int)  # [strands] Newton iterations the last substep ran (both passes)
    contact_normal: wp.array2d(dtype=wp.vec3)  # this substep's head / comb contact normal; zero: none
    x_solve: wp.array2d(dtype=wp.vec3)  # m, relative, at the solve's start (for the comb's load)


@wp.func
def skew(a: wp.vec3) -> wp.mat33:
    """S(a) with S(a) b = a x b."""
    return wp.mat33(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)


@wp.func
def world_inertia(q: wp.quat, inv_inertia: wp.vec3) -> wp.mat33:
    """Inverse inertia tensor R diag(inv_inertia) R^T in the world frame."""
    R = wp.quat_to_matrix(q)
    return R @ wp.diag(inv_inertia) @ wp.transpose(R)


@wp.func
def stretch_value(xa: wp.vec3, xb: wp.vec3, q: wp.quat, length: float) -> wp.vec3:
    return (xb - xa) / length - wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))


@wp.func
def relative_rotation(qa: wp.quat, qb: wp.quat) -> wp.quat:
    """qa^* qb in the hemisphere w >= 0."""
    r = wp.quat_inverse(qa) * qb
    if r[3] < 0.0:
        r = wp.quat(-r[0], -r[1], -r[2], -r[3])
    return r


@wp.func
def bend_value(qa: wp.quat, qb: wp.quat, lbar: float, rest: wp.vec3) -> wp.vec3:
    r = relative_rotation(qa, qb)
    return wp.vec3(r[0], r[1], r[2]) * (2.0 / lbar) - rest


@wp.func
def bend_jacobian(qa: wp.quat, qb: wp.quat, lbar: float) -> wp.mat33:
    """d C_b / d theta_b (= -d C_b / d theta_a) for world-frame rotation increments theta."""
    r = relative_rotation(qa, qb)
    rv = wp.vec3(r[0], r[1], r[2])
    R = wp.quat_to_matrix(qa)
    return (wp.identity(n=3, dtype=float) * r[3] - skew(rv)) @ wp.transpose(R) * (1.0 / lbar)


@wp.func
def put(m: mat66, r0: int, c0: int, b: wp.mat33) -> mat66:
    out = mat66(m)
    for i in range(3):
        for j in range(3):
            out[r0 + i, c0 + j] = b[i, j]
    return out


@wp.func
def inverse66(a: mat66) -> mat66:
    """Gauss-Jordan inverse without pivoting: the pivots of an SPD matrix are positive."""
    m = mat66(a)
    inv = wp.identity(n=6, dtype=float)
    for k in range(6):
        piv = 1.0 / m[k, k]
        for j in range(6):
            m[k, j] = m[k, j] * piv
            inv[k, j] = inv[k, j] * piv
        for i in range(6):
            if i != k:
                f = m[i, k]
                for j in range(6):
                    m[i, j] = m[i, j] - f * m[k, j]
                    inv[i, j] = inv[i, j] - f * inv[k, j]
    return inv


@wp.func
def joint_length(rod: RodArrays, g: int, k: int) -> float:
    return rod.joint_length[g, k]


@wp.func
def inv_mass_matrix(rod: RodArrays, g: int, i: int) -> wp.mat33:
    """Inverse mass of vertex i as a matrix: w I, or w (I - n n^T) for a vertex held on a head or comb
    contact (normal n) in the contact pass, which may only slide along the collider's tangent plane."""
    n = rod.contact_normal[g, i]
    return (wp.identity(n=3, dtype=float) - wp.outer(n, n)) * rod.inv_mass[g, i]


@wp.func
def held(rod: RodArrays, g: int, i: int) -> bool:
    return not (rod.contact_normal[g, i] == wp.vec3(0.0, 0.0, 0.0))


@wp.func
def frame_rotation(q: wp.quat, dtheta: wp.vec3) -> wp.quat:
    """q turned by the small world-frame rotation dtheta, renormalised."""
    dq = wp.quat(dtheta[0], dtheta[1], dtheta[2], 0.0) * q
    return wp.normalize(q + dq * 0.5)


@wp.kernel(enable_backward=False)
def integrate_rods(
    rod: RodArrays,
    v: wp.array(dtype=wp.vec3),
    x_abs: wp.array(dtype=wp.vec3),
    x_start_abs: wp.array(dtype=wp.vec3),
    gravity_on: wp.array(dtype=int),
    paused: wp.array(dtype=int),
    head_pose0: wp.array(dtype=wp.transform),
    head_pose1: wp.array(dtype=wp.transform),
    contact_depth: wp.array(dtype=float),
    gravity: wp.array(dtype=wp.vec3),
    params: RodParams,
    alpha: float,
    strands_per_world: int,
):
    """Predict every vertex (velocity plus gravity) and segment frame (angular velocity); pinned vertices and
    segments follow the head. Launch dim (strands, N)."""
    g, i = wp.tid()
    N = rod.x.shape[1]
    w = g // strands_per_world
    p = g * N + i
    rod.x_start[g, i] = rod.x[g, i]
    contact_depth[p] = 0.0
    if i < N - 1:
        rod.q_start[g, i] = rod.q[g, i]
    if paused[w] != 0:
        return
    pose = pose_lerp(head_pose0[w], head_pose1[w], alpha)
    anchor = rod.anchor[g]
    if rod.inv_mass[g, i] == 0.0:
        moved = wp.transform_point(pose, anchor) - anchor
        rod.x[g, i] = wp.transform_vector(pose, rod.rest_rel[g, i]) + moved
    else:
        vel = v[p] * params.damping + gravity[w] * (params.dt * float(gravity_on[g]))
        v[p] = vel
        rod.x[g, i] = rod.x[g, i] + vel * params.dt
    if i < N - 1:
        if rod.inv_inertia[g, i] == wp.vec3(0.0, 0.0, 0.0):
            rod.q[g, i] = wp.transform_get_rotation(pose) * rod.q_rest[g, i]
        else:
            rod.q[g, i] = frame_rotation(rod.q[g, i], rod.omega[g, i] * params.dt)
    x_abs[p] = anchor + rod.x[g, i]
    x_start_abs[p] = anchor + rod.x_start[g, i]


@wp.kernel(enable_backward=False)
def add_contact_shift(
    rod: RodArrays, shift: wp.array(dtype=wp.vec3), x_abs: wp.array(dtype=wp.vec3), paused: wp.array(dtype=int)
):
    """Apply the inter-strand contacts' shift of each vertex (`contacts.apply_contact_deltas` into a zeroed
    array), launch dim (strands, N)."""
    g, i = wp.tid()
    N = rod.x.shape[1]
    d = shift[g * N + i]
    if d == wp.vec3(0.0, 0.0, 0.0):
        return
    rod.x[g, i] = rod.x[g, i] + d
    x_abs[g * N + i] = rod.anchor[g] + rod.x[g, i]


@wp.func
def stretch_active(rod: RodArrays, g: int, k: int) -> bool:
    return rod.inv_mass[g, k] + rod.inv_mass[g, k + 1] > 0.0 or not (rod.inv_inertia[g, k] == wp.vec3(0.0, 0.0, 0.0))


@wp.func
def bend_active(rod: RodArrays, g: int, k: int, segments: int) -> bool:
    if k >= segments - 1:
        return False
    zero = wp.vec3(0.0, 0.0, 0.0)
    return not (rod.inv_inertia[g, k] == zero and rod.inv_inertia[g, k + 1] == zero)


@wp.func
def eliminate(rod: RodArrays, g: int, h: float, gamma: wp.vec2, segments: int) -> float:
    """Assemble the linearised system block by block and eliminate forward (block Thomas); returns the
    largest residual |C + alpha~ lambda| (strain; bend-twist rows times l_bar: rad)."""
    inv_h2 = 1.0 / (h * h)
    res = float(0.0)
    eye = wp.identity(n=3, dtype=float)
    zero3 = wp.mat33()
    for k in range(segments):
        qk = rod.q[g, k]
        Rk = wp.quat_to_matrix(qk)
        d3 = wp.quat_rotate(qk, wp.vec3(0.0, 0.0, 1.0))
        Wk = world_inertia(qk, rod.inv_inertia[g, k])
        lk = rod.rest_length[g, k]
        wa = rod.inv_mass[g, k]
        wb = rod.inv_mass[g, k + 1]
        D = mat66()
        U = mat66()
        r = vec6()
        Sd = skew(d3)
        if stretch_active(rod, g, k):
            cs = stretch_value(rod.x[g, k], rod.x[g, k + 1], qk, lk)
            alpha_s = Rk @ wp.diag(rod.stretch_compliance[g, k]) @ wp.transpose(Rk) * inv_h2
            lam = rod.lam_s[g, k]
            res = wp.max(res, wp.max(wp.abs(cs + alpha_s @ lam)))
            rs = (-cs - alpha_s @ lam - (cs - rod.c0_s[g, k]) * gamma[0]) / (1.0 + gamma[0])
            mass = eye * ((wa + wb) / (lk * lk))
            if held(rod, g, k) or held(rod, g, k + 1):
                mass = (inv_mass_matrix(rod, g, k) + inv_mass_matrix(rod, g, k + 1)) * (1.0 / (lk * lk))
            Dss = mass + Sd @ Wk @ wp.transpose(Sd) + alpha_s / (1.0 + gamma[0])
            D = put(D, 0, 0, Dss)
            for i in range(3):
                r[i] = rs[i]
            if k + 1 < segments:
                coupling = eye * (-wb / (lk * rod.rest_length[g, k + 1]))
                if held(rod, g, k + 1):
                    coupling = inv_mass_matrix(rod, g, k + 1) * (-1.0 / (lk * rod.rest_length[g, k + 1]))
                U = put(U, 0, 0, coupling)
        else:
            D = put(D, 0, 0, eye)
        if bend_active(rod, g, k, segments):
            q1 = rod.q[g, k + 1]
            lbar = joint_length(rod, g, k)
            Gk = bend_jacobian(qk, q1, lbar)
            W1 = world_inertia(q1, rod.inv_inertia[g, k + 1])
            cb = bend_value(qk, q1, lbar, rod.darboux[g, k])
            alpha_b = wp.diag(rod.bend_compliance[g, k]) * inv_h2
            lam = rod.lam_b[g, k]
            res = wp.max(res, wp.max(wp.abs(cb + alpha_b @ lam)) * lbar)
            rb = (-cb - alpha_b @ lam - (cb - rod.c0_b[g, k]) * gamma[1]) / (1.0 + gamma[1])
            Dsb = -(Sd @ Wk @ wp.transpose(Gk))
            if not stretch_active(rod, g, k):
                Dsb = zero3
            D = put(D, 0, 3, Dsb)
            D = put(D, 3, 0, wp.transpose(Dsb))
            D = put(D, 3, 3, Gk @ (Wk + W1) @ wp.transpose(Gk) + alpha_b / (1.0 + gamma[1]))
            for i in range(3):
                r[3 + i] = rb[i]
            d3n = wp.quat_rotate(q1, wp.vec3(0.0, 0.0, 1.0))
            U = put(U, 3, 0, Gk @ W1 @ wp.transpose(skew(d3n)))
            if bend_active(rod, g, k + 1, segments):
                G1 = bend_jacobian(q1, rod.q[g, k + 2], joint_length(rod, g, k + 1))
                U = put(U, 3, 3, -(Gk @ W1 @ wp.transpose(G1)))
        else:
            D = put(D, 3, 3, eye)
        if k > 0:
            Up = rod.upper[g, k - 1]
            L = wp.transpose(Up) @ rod.d_inv[g, k - 1]
            D = D - L @ Up
            r = r - L @ rod.y[g, k - 1]
        rod.d_inv[g, k] = inverse66(D)
        rod.upper[g, k] = U
        rod.y[g, k] = r
    return res


@wp.func
def substitute_and_apply(rod: RodArrays, g: int, segments: int):
    """Back-substitute the multipliers and move the vertices and frames by W J^T dlambda."""
    last = segments - 1
    rod.y[g, last] = rod.d_inv[g, last] @ rod.y[g, last]
    for n in range(1, segments):
        k = last - n
        rod.y[g, k] = rod.d_inv[g, k] @ (rod.y[g, k] - rod.upper[g, k] @ rod.y[g, k + 1])
    zero = wp.vec3(0.0, 0.0, 0.0)
    prev_s = zero  # dlambda_s of segment k - 1
    prev_gb = zero  # G_{k-1}^T dlambda_b of joint k - 1
    for k in range(segments + 1):
        zs = zero
        zb = zero
        if k < segments:
            z = rod.y[g, k]
            zs = wp.vec3(z[0], z[1], z[2])
            zb = wp.vec3(z[3], z[4], z[5])
            rod.lam_s[g, k] = rod.lam_s[g, k] + zs
            rod.lam_b[g, k] = rod.lam_b[g, k] + zb
        wi = rod.inv_mass[g, k]
        if wi > 0.0:
            dx = zero
            if k > 0:
                dx = prev_s / rod.rest_length[g, k - 1]
            if k < segments:
                dx = dx - zs / rod.rest_length[g, k]
            if held(rod, g, k):
                rod.x[g, k] = rod.x[g, k] + inv_mass_matrix(rod, g, k) @ dx
            else:
                rod.x[g, k] = rod.x[g, k] + dx * wi
        if k < segments:
            qk = rod.q[g, k]
            gb = zero
            if bend_active(rod, g, k, segments):
                gb = wp.transpose(bend_jacobian(qk, rod.q[g, k + 1], joint_length(rod, g, k))) @ zb
            inv_i = rod.inv_inertia[g, k]
            if not (inv_i == zero):
                d3 = wp.quat_rotate(qk, wp.vec3(0.0, 0.0, 1.0))
                torque = wp.transpose(skew(d3)) @ zs - gb + prev_gb
                rod.q[g, k] = frame_rotation(qk, world_inertia(qk, inv_i) @ torque)
            prev_gb = gb
        prev_s = zs


@wp.func
def newton_pass(rod: RodArrays, g: int, h: float, gamma: wp.vec2, segments: int, params: RodParams):
    """Newton iterations of the direct solve until every residual is under the tolerance (at most
    `iterations`); the multipliers keep accumulating. Returns (largest residual, iterations run)."""
    used = int(0)
    res = float(0.0)
    for it in range(params.iterations + 1):
        res = eliminate(rod, g, h, gamma, segments)
        if it == params.iterations or res < params.tolerance:
            break
        substitute_and_apply(rod, g, segments)
        used = it + 1
    return res, used


@wp.func
def project_contacts(
    rod: RodArrays,
    g: int,
    xa: wp.array(dtype=wp.vec3),
    xsa: wp.array(dtype=wp.vec3),
    head: HeadCollider,
    tool: ToolCollider,
    active: bool,
    poses: SubstepPoses,
    w: int,
    params: RodParams,
    rec: ContactRecord,
    first: bool,
) -> bool:
    """Head and comb particle contacts of strand g (absolute positions xa, xsa: its rows of the solver's
    arrays); each vertex they move is held on its contact (`contact_normal`: the direction it was pushed).
    first: this substep's first projection (computes the head slacks); else only vertices not held yet.
    Returns whether any vertex moved."""
    N = rod.x.shape[1]
    base = g * N
    zero = wp.vec3(0.0, 0.0, 0.0)
    pose = poses.head[w]
    pose_prev = poses.head_prev[w]
    inv_dt = 1.0 / params.dt
    anchor = rod.anchor[g]
    touched = bool(False)
    for i in range(N):
        p = base + i
        before = anchor + rod.x[g, i]
        xa[i] = before
        # A held vertex stays on its contact's tangent plane, outside a convex collider; the comb test is not
        # idempotent (a path from the substep start to a point on the surface may cut the capsule), so it
        # is not projected twice.
        if rod.inv_mass[g, i] != 0.0 and (first or not held(rod, g, i)):
            if first:
                head.slack[p] = head_slack(xsa[i], head, pose, p)
            collide_head(xa, xsa, i, head, pose, pose_prev, inv_dt, rec, p)
            if active and tool.touches[p] != 0:
                collide_tool_particle(
                    xa,
                    xsa,
                    i,
                    tool,
                    poses.tip0[w],
                    poses.axis0[w],
                    poses.tip1[w],
                    poses.axis1[w],
                    params.radius,
                    inv_dt,
                    rec,
                    p,
                )
            moved = xa[i] - before
            if not (moved == zero):
                rod.x[g, i] = rod.x[g, i] + moved
                rod.contact_normal[g, i] = wp.normalize(moved)
                touched = True
    return touched


@wp.kernel(enable_backward=False)
def solve_rods(
    rod: RodArrays,
    x_abs: wp.array2d(dtype=wp.vec3),
    x_start_abs: wp.array2d(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    gravity_on: wp.array(dtype=int),
    paused: wp.array(dtype=int),
    head: HeadCollider,
    tool: ToolCollider,
    tool_active: wp.array(dtype=int),
    poses: SubstepPoses,
    rec: ContactRecord,
    tool_impulse: wp.array(dtype=wp.vec3),
    speed_capped: wp.array(dtype=int),
    params: RodParams,
    strands_per_world: int,
):
    """One substep of strand g (launch dim: strands): the direct solve (`newton_pass`); head and comb
    particle contacts; if any vertex touched, a second pass of the solve with those vertices held on their
    contacts (each slides only along its collider's tangent plane, `inv_mass_matrix`), so the contacts'
    shifts do not leave segments stretched, and a last contact projection for vertices the pass moved into a
    collider; velocities from the positions and frames, and the comb's load.

    The comb's load is its impulse on each vertex touching it, momentum balance per vertex: the mass times
    the vertex's displacement over the solve and contacts, less the rod's impulse on it (J^T lambda of the
    adjacent stretch-shear multipliers), plus the mass times the velocity change friction makes; summed per
    world into `tool_impulse` (kg m per substep, as the XPBD strands report it; `HairSolver.tool_force`)."""
    g = wp.tid()
    w = g // strands_per_world
    if paused[w] != 0:
        return
    N = rod.x.shape[1]
    segments = N - 1
    h = params.dt
    tau = rod.damping[g]
    gamma = wp.vec2(tau[0] / h, tau[1] / h)
    zero = wp.vec3(0.0, 0.0, 0.0)
    for k in range(N):
        rod.contact_normal[g, k] = zero
        rod.x_solve[g, k] = rod.x[g, k]
    for k in range(segments):
        rod.lam_s[g, k] = zero
        rod.lam_b[g, k] = zero
        rod.c0_s[g, k] = stretch_value(
            rod.x_start[g, k], rod.x_start[g, k + 1], rod.q_start[g, k], rod.rest_length[g, k]
        )
        if k < segments - 1:
            rod.c0_b[g, k] = bend_value(
                rod.q_start[g, k], rod.q_start[g, k + 1], joint_length(rod, g, k), rod.darboux[g, k]
            )
    res, used = newton_pass(rod, g, h, gamma, segments, params)
    active = tool_active[w] != 0
    xa = x_abs[g]
    xsa = x_start_abs[g]
    if project_contacts(rod, g, xa, xsa, head, tool, active, poses, w, params, rec, True):
        res2, used2 = newton_pass(rod, g, h, gamma, segments, params)
        res = res2
        used = used + used2
        project_contacts(rod, g, xa, xsa, head, tool, active, poses, w, params, rec, False)
    rod.residual[g] = res
    rod.iterations_used[g] = used

    base = g * N
    pose = poses.head[w]
    pose_prev = poses.head_prev[w]
    inv_dt = 1.0 / h
    rest_speed = float(0.0)
    if gravity_on[g] == 0:
        rest_speed = params.rest_speed
    x_rel = rod.x[g]
    xs_rel = rod.x_start[g]
    w_row = rod.inv_mass[g]
    for i in range(N):
        p = base + i
        wi = w_row[i]
        on_comb = wi > 0.0 and rec.depth[p] > 0.0 and rec.kind[p] == CONTACT_TOOL
        load = zero
        if on_comb:
            pull = zero  # the rod's impulse on the vertex x h: J^T lambda of its segments' stretch-shear rows
            if i > 0:
                pull = rod.lam_s[g, i - 1] / rod.rest_length[g, i - 1]
            if i < segments:
                pull = pull - rod.lam_s[g, i] / rod.rest_length[g, i]
            load = (x_rel[i] - rod.x_solve[g, i]) / wi - pull
        # mass_scale 0: the XPBD strands' load (net correction only) is not used here
        update_velocity(
            x_rel,
            xs_rel,
            v,
            w_row,
            rec,
            tool_impulse,
            speed_capped,
            i,
            p,
            w,
            h,
            0.0,
            rest_speed,
            0.0,
            pose,
            pose_prev,
            zero,
        )
        if on_comb:
            load = load + (v[p] - (x_rel[i] - xs_rel[i]) * inv_dt) * (h / wi)
            wp.atomic_add(tool_impulse, w, load)
    for k in range(segments):
        dq = rod.q[g, k] * wp.quat_inverse(rod.q_start[g, k])
        if dq[3] < 0.0:
            dq = wp.quat(-dq[0], -dq[1], -dq[2], -dq[3])
        rod.omega[g, k] = wp.vec3(dq[0], dq[1], dq[2]) * (2.0 * inv_dt)
