"""The per-strand constraint solve: one thread block per strand runs a substep's constraint iterations,
head and comb contacts, follow-the-leader sweep and velocity update in a single launch (`solve_strands`),
or stops after the iterations and leaves the sweep and the update to `sweep_strands` and `finish_strands`.

The iterations run as coloured Gauss-Seidel phases separated by block barriers; no two constraints of a
phase share a particle (deterministic without atomics): stretch (i, i+1): colour i % 2; angle (i-k, i, i+k):
colour (i // k) % 3; comb-segment (i, i+1): i % 2. Lane l of a block handles vertices l, l + lanes, ...; on
the CPU a block is one thread (lanes = 1), which sweeps the phases in the same order, so both devices compute
the same Gauss-Seidel iteration.

The block keeps its strand's state in shared memory for the whole substep (positions, substep-start
positions, inverse masses, rest data, multipliers): each phase reads what neighbouring lanes wrote in the
previous one, and shared memory keeps those reads on chip. The phase functions index these strand-local
arrays by vertex i; the contact record, velocities and head margins stay global, indexed by particle
p = base + i.
"""

# No `from __future__ import annotations`: the tile annotations of `solve_strands` name its closure's
# vertex count, which string annotations could not resolve.
import functools

import warp as wp

from hairbot.sim.kernels.colliders import (
    CONTACT_HEAD,
    CONTACT_TOOL,
    ContactRecord,
    HeadCollider,
    ToolCollider,
    collide_head,
    collide_tool_particle,
    collide_tool_segment,
    comb_margin,
    head_contact,
    head_slack,
    head_velocity,
    record_contact,
    segment_clear_of_comb,
    tool_contact,
    tool_velocity,
)
from hairbot.sim.kernels.constraints import angle_phase, at_length, stretch_phase
from hairbot.sim.kernels.step import SubstepPoses, update_velocity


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
    """Constants of the strand solve, from the `SimConfig` (built once per solver)."""

    stretch_iterations: int
    bending_iterations: int
    twist_iterations: int
    alpha_stretch: float  # compliance / substep_dt^2
    alpha_bend: float
    alpha_twist: float
    relax: float  # scale of every constraint correction
    radius: float  # particle radius, m
    dt: float  # substep, s
    inextensible: int  # run the follow-the-leader sweep (zero stretch compliance)
    ftl_correction: float  # the sweep's velocity correction scale s (`SimConfig.ftl_velocity_correction`; 0: none)
    slip_stretch: float  # relative length error past which a strand slips past the comb
    mass_scale: float  # particle mass per unit inverse mass, for the comb's load
    rest_speed: float  # m/s; strands without gravity: slower particles stop
    max_speed: float  # m/s; no particle leaves a substep faster relative to the head (0: no bound)
    sleep_at_rest: int  # skip the solve of strands at rest that nothing can touch


HEAD_ROUNDS = wp.constant(12)
"""Rounds of `follow_the_leader`'s head / rest-length alternation. Most vertices settle in one or two; where a
strand lies along the scalp, the trilinear field's gradient is off the surface normal and each push
undershoots, so those take more."""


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
    shift: wp.array(dtype=wp.vec3),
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
    Each vertex's shift by the sweep goes to `shift` (global, particle p; zero for pinned vertices), for the
    velocity correction (`ftl_velocity`).
    """
    # The chain is carried in registers (prev, cur): each vertex is read and written once.
    prev = x[0]
    for i in range(1, num_vertices):
        p = base + i
        cur = x[i]
        if inv_mass[i] == 0.0:
            shift[p] = wp.vec3(0.0, 0.0, 0.0)
            prev = cur
            continue
        before = cur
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
                    record_contact(
                        rec, p, hn, hd, head_velocity(cur, pose, pose_prev, inv_dt), head.friction, CONTACT_HEAD
                    )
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
        shift[p] = cur - before
        x[i] = cur
        prev = cur


@wp.func
def ftl_velocity(
    shift: wp.array(dtype=wp.vec3), scale: float, inv_mass: float, p: int, i: int, num_vertices: int, inv_dt: float
) -> wp.vec3:
    """The dynamic follow-the-leader velocity correction of vertex i (particle p), m/s: -scale x the sweep's
    shift of vertex i + 1 / dt (Mueller et al. 2012); zero for the tip, pinned vertices or scale 0."""
    if scale == 0.0 or inv_mass == 0.0 or i >= num_vertices - 1:
        return wp.vec3(0.0, 0.0, 0.0)
    return shift[p + 1] * (-scale * inv_dt)


@functools.cache
def solve_strands(
    num_vertices: int, fast_math: bool = False, max_registers: int | None = None, split_sweep: bool = False
) -> wp.Kernel:
    """The per-strand solve kernel for strands of `num_vertices` (tile shapes are compile-time constants).

    `fast_math` (the solver sets it on CUDA) compiles approximate division and square root, for speed. The
    CPU keeps IEEE arithmetic, so its results stay reproducible to the bit across versions of this code.
    `max_registers` caps the CUDA registers per thread (None: the compiler's choice); a lower cap buys
    occupancy with spills to local memory, most of them in the follow-the-leader sweep.
    `split_sweep`: the kernel ends after the iterations, writing the positions back and marking the strands it
    solved in `awake`; `sweep_strands` and `finish_strands` then run the sweep and the velocity update (the
    sweep, serial along a strand, runs on one lane of the block here and gets a thread per strand there)."""
    N = num_vertices
    M = STRAND_SHARED_FLOATS * N

    @wp.func_native(SHARED_VEC3_VIEW)
    def vec3_view(t: wp.tile(dtype=float, shape=(M,)), first: int, n: int) -> wp.array(dtype=wp.vec3): ...

    @wp.func_native(SHARED_FLOAT_VIEW)
    def float_view(t: wp.tile(dtype=float, shape=(M,)), first: int, n: int) -> wp.array(dtype=float): ...

    @wp.kernel(
        module="unique",
        enable_backward=False,
        module_options={"fast_math": fast_math},
        cuda_max_registers=max_registers,
    )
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
        ftl_shift: wp.array(dtype=wp.vec3),
        tool_impulse: wp.array(dtype=wp.vec3),
        speed_capped: wp.array(dtype=int),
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
                    angle_phase(
                        x_s,
                        inv_mass_s,
                        rest_bend_s,
                        lam_bend,
                        1,
                        params.alpha_bend,
                        params.relax,
                        color,
                        lane,
                        lanes,
                        N,
                    )
                    strand_barrier()
            if it < params.twist_iterations:
                for color in range(3):
                    angle_phase(
                        x_s,
                        inv_mass_s,
                        rest_twist_s,
                        lam_twist,
                        gap,
                        params.alpha_twist,
                        params.relax,
                        color,
                        lane,
                        lanes,
                        N,
                    )
                    strand_barrier()
            if it < params.stretch_iterations:  # last: the strand leaves each iteration near its length
                for color in range(2):
                    stretch_phase(
                        x_s,
                        inv_mass_s,
                        rest_length_s,
                        lam_stretch,
                        params.alpha_stretch,
                        params.relax,
                        color,
                        lane,
                        lanes,
                        N,
                    )
                    strand_barrier()
            for i in range(lane, N, lanes):  # head and comb contacts of every free particle
                p = base + i
                if inv_mass_s[i] != 0.0:
                    collide_head(x_s, x_start_s, i, head, pose, pose_prev, inv_dt, rec, p)
                    if active and tool.touches[p] != 0:
                        collide_tool_particle(
                            x_s, x_start_s, i, tool, tip0, axis0, tip1, axis1, params.radius, inv_dt, rec, p
                        )
                if active:
                    margin_s[i] = comb_margin(x_s[i], x_start_s[i], tool.slack[p])
            strand_barrier()
            if active:  # strand segments against the comb's core, so the comb cannot pass between two vertices
                for color in range(2):
                    for i in range(color + 2 * lane, N - 1, 2 * lanes):
                        if tool.touches[base + i + 1] != 0 and not segment_clear_of_comb(
                            margin_s[i], margin_s[i + 1], wp.length(x_s[i + 1] - x_s[i])
                        ):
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
                follow_the_leader(
                    x_s,
                    x_start_s,
                    inv_mass_s,
                    rest_length_s,
                    head,
                    tool,
                    active,
                    pose,
                    pose_prev,
                    tip0,
                    axis0,
                    tip1,
                    axis1,
                    rec,
                    ftl_shift,
                    params.radius,
                    inv_dt,
                    params.slip_stretch,
                    base,
                    N,
                )
            strand_barrier()  # the sweep's shifts (global) before any lane's velocity update reads them
        rest_speed = strand_rest_speed(params, gravity_on[g])
        for i in range(lane, N, lanes):
            update_velocity(
                x_s,
                x_start_s,
                v,
                inv_mass_s,
                rec,
                tool_impulse,
                speed_capped,
                i,
                base + i,
                w,
                params.dt,
                params.mass_scale,
                rest_speed,
                params.max_speed,
                pose,
                pose_prev,
                ftl_velocity(ftl_shift, params.ftl_correction, inv_mass_s[i], base + i, i, N, inv_dt),
            )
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
    ftl_shift: wp.array(dtype=wp.vec3),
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
    follow_the_leader(
        x[g],
        x_start[g],
        inv_mass[g],
        rest_length[g],
        head,
        tool,
        tool_active[w] != 0,
        poses.head[w],
        poses.head_prev[w],
        poses.tip0[w],
        poses.axis0[w],
        poses.tip1[w],
        poses.axis1[w],
        rec,
        ftl_shift,
        params.radius,
        1.0 / params.dt,
        params.slip_stretch,
        g * N,
        N,
    )


@wp.kernel(enable_backward=False)
def finish_strands(
    x: wp.array(dtype=wp.vec3),
    x_start: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    rec: ContactRecord,
    ftl_shift: wp.array(dtype=wp.vec3),
    tool_impulse: wp.array(dtype=wp.vec3),
    speed_capped: wp.array(dtype=int),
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
    update_velocity(
        x,
        x_start,
        v,
        inv_mass,
        rec,
        tool_impulse,
        speed_capped,
        p,
        p,
        w,
        params.dt,
        params.mass_scale,
        strand_rest_speed(params, gravity_on[g]),
        params.max_speed,
        poses.head[w],
        poses.head_prev[w],
        ftl_velocity(
            ftl_shift, params.ftl_correction, inv_mass[p], p, p - g * num_vertices, num_vertices, 1.0 / params.dt
        ),
    )
    if not (v[p] == wp.vec3(0.0, 0.0, 0.0)):
        resting[g] = 0
