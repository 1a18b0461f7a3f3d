"""XPBD constraints of a strand: distance (stretch) and angle (bending, twist) projections, and the coloured
Gauss-Seidel phases that apply them along a strand. Positions in m, angles in rad.

A phase's constraints share no particle, so the lanes of a strand's block project them in parallel without
atomics: stretch (i, i+1) has colour i % 2; angle (i-k, i, i+k) colour (i // k) % 3.
"""

import warp as wp

from hairbot.sim.kernels.geometry import EPS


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
    """Stretch constraints (i, i + 1) of one colour (i % 2), lane `lane` of `lanes` taking every lanes-th."""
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
    j % lanes, so the lanes share the colour evenly (rather than each lane striding over every centre and
    skipping the other colours'). A one-lane (CPU) block takes them in increasing i."""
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
