"""Procedural hairstyles on the mannequin: `HairstyleConfig` -> `generate_hairstyle` -> `Strands`.

No data downloads: a hairstyle is grown. Roots are spread evenly over the SCALP region of `default_head()`
(area-uniform samples on the mesh, moved onto the zero level of the distance grid the solver collides with,
thinned by farthest-point sampling). Every strand then grows in small steps (at most `DENSE_STEP_M`), all
strands at once (numpy over strands, a loop over steps):

1. It leaves the scalp between the surface normal and its comb direction, and turns, on the length scale
   `lift`, toward a target direction: the comb direction projected on the scalp's tangent plane (strongest
   close to the scalp) plus `droop` times gravity (-z), plus a little per-strand wander (`noise`).
2. After each step a vertex closer to the head than the strand's stand-off is pushed out along the distance
   gradient and the inward part of the direction is removed, so the strand slides over the head like combed
   hair. The stand-off rises from 0 at the root to `standoff` + `volume` x (root height on the scalp), so
   strands from higher up lie over those from below, as real hair does.
3. A strand stops at its length (`length`, `length_variation`, `layering`, `asymmetry`), where it crosses the
   cut plane (`cut_height`, `cut_slope`, a bob), or where it would enter the face guard in front of the
   eyes (fringes end at the brow line, and no style hangs over the eyes).

Then clumps (strands pulled toward the guide strand whose centre line runs nearest, more toward the tips;
the centre lines are pushed back out where that cut a corner), curls (a helix of radius `curl_radius` and
pitch `curl_pitch` around the centre line, in a parallel-transport frame; clumped strands share their guide's
phase so ringlets stay coherent). Curls need no push: the centre line keeps the curl radius as extra
clearance and the distance field is 1-Lipschitz. Last, the dense polyline is resampled to `num_vertices`
with equal chords (uniform rest lengths) and a final push catches what the resampling's chords may cut.

Guarantees (tested): roots in `HeadRegion.SCALP`, every other vertex outside the head (sdf >= min(standoff,
0.5 x its arc distance from the root), `clearance`), no vertex in the face guard, same seed -> same strands.
Head frame (`hairbot.head`): x lateral, y toward the face, z up, metres.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from hairbot.hair.hairstyle_config import (  # noqa: F401  (HairstyleConfig and the landmarks: re-exported)
    CROWN_WHORL,
    FACE_GUARD_CENTER_XZ,
    FACE_GUARD_RADII_XZ,
    FACE_GUARD_Y,
    PONYTAIL_AXIS,
    PONYTAIL_TIE_Y,
    REAR_WHORL,
    SCALP_TOP_Z,
    HairstyleConfig,
)
from hairbot.hair.strands import Strands, farthest_point_indices, resample_polylines
from hairbot.head import (
    CRANIUM_CENTER,
    HeadModel,
    HeadRegion,
    default_head,
    hairline_z,
    head_regions,
)

DENSE_STEP_M = 0.002
"""Longest growth step, m (finer when num_vertices asks for it: at least two steps per final segment)."""
_PONYTAIL_GATHER_M = 0.02
"""A ponytail strand joins the tail once it comes this close to the tie, m."""
_GUARD_MARGIN_M = 0.005
"""Strands stop this far short of the face guard, so the chords of the final resampling (shorter than twice
this) cannot cut into it, m."""
_SLACK_MARGIN_M = 1e-4
"""Allowance for the first-order skin-distance estimates kept during growth, m."""
_PUSH_PASSES = 6
_PUSH_EPS_M = 2e-5
"""Pushes aim this far past the required distance, so float rounding cannot leave a vertex just short, m."""
_COMB_GAIN = 3.0
"""The comb's weight against gravity on the scalp at comb_strength 1: combed hair follows the comb over the
top of the head even where the slope runs the other way; gravity takes over once the hair leaves the head."""
_CLOSE_TO_SCALP_M = 0.03
"""Decay length of the comb's pull with distance from a strand's stand-off surface, m."""
_GROWTH_CLEARANCE_SLOPE = 0.8
"""Centre lines leave the scalp at least this steeply (skin distance per arc length), above the 0.5 that
`clearance` guarantees, so chords and curls near the root keep the guarantee without a push."""
_MIN_CUT_LENGTH_M = 0.02
"""Strands are never cut (by the cut plane) shorter than this, m."""


def generate_hairstyle(cfg: HairstyleConfig) -> Strands:
    """Grow the hairstyle `cfg` describes on `default_head()`. Deterministic in `cfg.seed`."""
    cfg.validate()
    rng = np.random.default_rng(cfg.seed)
    field = _head_field()
    roots, normals = sample_scalp_roots(cfg.num_strands, rng)
    plan = _plan_strands(cfg, roots, rng)
    dense, skin, counts, step = _grow(cfg, plan, roots, normals, field)  # [S, M, 3], [S, M], [S], m
    phase = plan.phase
    if cfg.clumps:  # blending toward a guide can cut a corner into the head: push the centre lines back
        clumped, phase = _clump(cfg, plan, dense, counts)
        want = _centre_clearance(plan, np.arange(dense.shape[1]) * step, cfg.standoff)
        # The distance field is 1-Lipschitz: only a vertex that moved further than its slack can be too close.
        moved = np.linalg.norm(clumped - dense, axis=-1) > skin - want - _SLACK_MARGIN_M
        dense = _push_outside(clumped, want, field, moved)
    if cfg.curl_radius > 0.0:
        dense = _curl(plan, phase, dense, counts, step)
        # A curl can swing into the face guard the centre line kept out of: end the strand before it.
        entered = in_face_guard(dense, _GUARD_MARGIN_M) & (np.arange(dense.shape[1])[None, :] < counts[:, None])
        counts = np.where(entered.any(axis=1), np.maximum(np.argmax(entered, axis=1), 2), counts)
    positions = resample_polylines(dense, counts, cfg.num_vertices, equal_chords=True).astype(np.float64)
    arc = np.concatenate(
        [np.zeros((len(positions), 1)), np.cumsum(np.linalg.norm(np.diff(positions, axis=1), axis=-1), axis=1)], axis=1
    )
    positions = _push_outside(positions, clearance(arc, cfg.standoff), field)  # a safety net; rarely moves
    return Strands(positions, style=cfg.name, twist_gap=cfg.twist_gap)


def in_face_guard(points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """[..., 3] m -> [...] bool: inside the face guard (in front of the face, below the brows), grown by
    `margin` m on every side."""
    p = np.asarray(points)
    xz = (p[..., [0, 2]] - FACE_GUARD_CENTER_XZ) / (FACE_GUARD_RADII_XZ + margin)
    return (p[..., 1] > FACE_GUARD_Y - margin) & ((xz**4).sum(axis=-1) < 1.0)


def sample_scalp_roots(count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """`count` roots spread evenly over the scalp of `default_head()`: area-uniform samples on the mesh's
    SCALP faces, moved onto the zero level of the distance grid (the surface the solver sees; the mesh differs
    from it by a fraction of a millimetre), kept where `head_regions` agrees they are scalp, and thinned 2:1
    by farthest-point sampling. Returns (points [count, 3], outward normals [count, 3]), m."""
    head, field = default_head(), _head_field()
    points, normals = np.empty((0, 3)), np.empty((0, 3))
    while len(points) < 2 * count:
        p, _ = head.sample_surface(2 * count, rng, HeadRegion.SCALP)
        for _ in range(3):  # Newton steps onto sdf = 0
            phi, grad = field.sample(p)
            p = p - phi[:, None] * grad
        phi, n = field.sample(p)
        keep = (head_regions(p) == HeadRegion.SCALP) & (np.abs(phi) < 1e-6)
        points, normals = np.concatenate([points, p[keep]]), np.concatenate([normals, n[keep]])
    pick = farthest_point_indices(points[: 2 * count], count, rng)
    return points[pick], normals[pick]


# ---------------------------------------------------------------------------------------------------------
# Per-strand plan: lengths, stand-offs, comb directions, wander.
@dataclass(frozen=True)
class _Plan:
    length: np.ndarray  # [S] m, centre-line length
    offset: np.ndarray  # [S] m, stand-off of the centre line from the skin once past the root ramp
    ramp: float  # m, arc length over which stand-off and curl radius grow from 0 (the root) to full
    comb: np.ndarray  # [S, 3] unit world direction the strand is combed toward (unused for ponytails)
    wander: np.ndarray  # [S, 2, 3] start and end wander vectors
    guides: np.ndarray  # [clumps] strand indices of the clump guides (farthest-point sampled roots)
    phase: np.ndarray  # [S] curl phase, rad
    pitch: np.ndarray  # [S] m
    radius: np.ndarray  # [S] m


def _centre_clearance(plan: _Plan, arc: np.ndarray, standoff: float) -> np.ndarray:
    """Least skin distance of the centre lines at arc length `arc` ([M] or scalar, m) -> [S, M] or [S] m.

    It is the final guarantee `clearance` plus the curl radius there, so that the helix, which stays within
    that radius of the centre line, keeps `clearance` (the distance field is 1-Lipschitz); and past the ramp
    at least the strand's own layered stand-off.
    """
    a = np.asarray(arc, dtype=np.float64)
    ramp = np.minimum(1.0, a / plan.ramp)
    curl = np.multiply.outer(plan.radius, ramp)
    base = np.minimum(standoff, _GROWTH_CLEARANCE_SLOPE * a)
    return np.maximum(base + curl, np.multiply.outer(plan.offset, ramp))


def _plan_strands(cfg: HairstyleConfig, roots: np.ndarray, rng: np.random.Generator) -> _Plan:
    s = len(roots)
    x, y, z = roots.T
    hairline = hairline_z(roots)
    height = np.clip((z - hairline) / np.maximum(SCALP_TOP_Z - hairline, 1e-6), 0.0, 1.0)  # 0 hairline, 1 top
    side = np.where(x >= cfg.part_x, 1.0, -1.0)

    # Comb direction at the root, as a world direction the strand keeps being pulled toward.
    ex, ey, ez = np.eye(3)
    if cfg.comb == "down" and cfg.parting != "none":
        away = side[:, None] * ex + 0.45 * -ey + 0.2 * -ez  # away from the part, a little back
        radial = _unit(roots - np.array([cfg.part_x, CROWN_WHORL[1], CROWN_WHORL[2]]))
        front = _smoothstep((y - (CROWN_WHORL[1] - 0.03)) / 0.05)[:, None]
        comb = _unit(front * _unit(away) + (1.0 - front) * radial)
    elif cfg.comb == "down":
        comb = _unit(roots - CROWN_WHORL)
    elif cfg.comb == "back":
        comb = np.tile(_unit(-ey - 0.3 * ez), (s, 1))
    else:  # "forward" (ponytails are pulled toward the tie while growing; this is unused for them)
        comb = _unit(roots - REAR_WHORL + np.array([0.0, 0.06, 0.0]))

    length = cfg.length * (1.0 + cfg.length_variation * np.clip(rng.standard_normal(s), -2.5, 2.5))
    length *= 1.0 - cfg.layering * height
    length *= 1.0 + cfg.asymmetry * np.tanh(x / 0.04)
    if cfg.fringe_length > 0.0:
        azimuth = np.arctan2(x, y - CRANIUM_CENTER[1])  # 0 toward the face
        fringe = (np.abs(azimuth) < cfg.fringe_coverage * np.radians(65.0)) & (z < hairline + 0.04) & (y > 0.0)
        comb[fringe] = _unit(ey + 0.25 * -ez + 0.2 * np.sign(x[fringe])[:, None] * ex)
        fringe_len = cfg.fringe_length * (1.0 + 0.1 * np.clip(rng.standard_normal(s), -2.5, 2.5))
        length = np.where(fringe, fringe_len, length)

    radius = cfg.curl_radius * (1.0 + 0.15 * np.clip(rng.standard_normal(s), -2.5, 2.5))
    offset = cfg.standoff + cfg.volume * height + radius + 0.001 * rng.random(s)
    wander = cfg.noise * rng.standard_normal((s, 2, 3)) / np.sqrt(3.0)
    guides = farthest_point_indices(roots, cfg.clumps, rng) if cfg.clumps else np.empty(0, dtype=np.int64)
    return _Plan(
        length=np.maximum(length, 0.01),
        offset=offset,
        ramp=max(cfg.lift, 0.01),
        comb=comb,
        wander=wander,
        guides=guides,
        phase=rng.uniform(0.0, 2.0 * np.pi, s),
        pitch=cfg.curl_pitch * (1.0 + 0.1 * np.clip(rng.standard_normal(s), -2.5, 2.5)),
        radius=radius,
    )


# ---------------------------------------------------------------------------------------------------------
# Growth.
def _grow(
    cfg: HairstyleConfig, plan: _Plan, roots: np.ndarray, normals: np.ndarray, field: "_HeadField"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Dense centre lines: ([S, M, 3] m, padded with each strand's last vertex; their skin distances [S, M] m;
    [S] vertex counts; the step, m)."""
    s = len(roots)
    steps = int(max(2 * (cfg.num_vertices - 1), np.ceil(plan.length.max() / DENSE_STEP_M)))
    h = float(plan.length.max() / steps)
    ponytail = cfg.comb == "ponytail"
    tie = np.array([0.0, PONYTAIL_TIE_Y, cfg.ponytail_height])
    gravity = np.array([0.0, 0.0, -cfg.droop])

    p = roots.astype(np.float64).copy()
    phi, grad = field.sample(p)
    comb = _toward(tie, p) if ponytail else plan.comb
    d = _unit(normals + 0.7 * _tangential(comb, normals))
    out = np.empty((steps + 1, s, 3))
    out[0] = p
    skin = np.zeros((steps + 1, s))  # skin distance of every vertex (after its push; estimate, see below)
    counts = np.ones(s, dtype=np.int64)
    active = np.ones(s, dtype=bool)
    gathered = np.zeros(s, dtype=bool)
    turn = min(h / cfg.lift, 1.0)
    for k in range(steps):
        arc = k * h
        # Target direction: comb along the scalp (fading away from it) + gravity + wander.
        close = np.exp(-np.maximum(phi - plan.offset, 0.0) / _CLOSE_TO_SCALP_M)[:, None]
        frac = np.clip(arc / plan.length, 0.0, 1.0)[:, None]
        wander = (1.0 - frac) * plan.wander[:, 0] + frac * plan.wander[:, 1]
        if ponytail:
            gathered |= np.linalg.norm(p - tie, axis=1) < _PONYTAIL_GATHER_M
            rel = p - tie
            along = rel @ PONYTAIL_AXIS
            radial = rel - along[:, None] * PONYTAIL_AXIS
            r = np.linalg.norm(radial, axis=1)
            spread = 0.008 + 0.08 * np.maximum(along, 0.0)  # the tail's radius widens below the tie
            squeeze = np.maximum(r - spread, 0.0) / (0.01 * np.maximum(r, 1e-9))
            tail = PONYTAIL_AXIS - squeeze[:, None] * radial + gravity
            pull = cfg.comb_strength * _unit(_tangential(tie - p, grad)) + 0.5 * _toward(tie, p)
            target = np.where(gathered[:, None], tail, pull) + wander
        else:
            # The comb's tangential part, not renormalised: it fades where the comb points into the head.
            target = _COMB_GAIN * cfg.comb_strength * close * _tangential(plan.comb, grad) + gravity + wander
        target = _unit(target, fallback=d)
        d = _unit(d + turn * (target - d), fallback=d)
        q = p + h * d
        # Keep out of the head: project onto the strand's stand-off surface, slide along it.
        phi_q, grad_q = field.sample(q)
        want = _centre_clearance(plan, arc + h, cfg.standoff)
        deep = np.maximum(want - phi_q, 0.0)
        q = q + deep[:, None] * grad_q
        inward = np.minimum(np.einsum("ij,ij->i", d, grad_q), 0.0)
        d = _unit(d - np.where(deep > 0.0, inward, 0.0)[:, None] * grad_q, fallback=d)
        # Stop: length reached, below the cut plane, or about to enter the face guard.
        stop = arc >= plan.length
        if cfg.cut_height is not None:
            cut = cfg.cut_height + cfg.cut_slope * q[:, 1] - 0.6 * cfg.asymmetry * q[:, 0]
            stop |= (q[:, 2] < cut) & (arc >= _MIN_CUT_LENGTH_M)
        stop |= in_face_guard(q, _GUARD_MARGIN_M)
        active &= ~stop
        p = np.where(active[:, None], q, p)
        # After a push of `deep` along the gradient the distance is phi_q + deep to first order.
        phi, grad = np.where(active, phi_q + deep, phi), np.where(active[:, None], grad_q, grad)
        counts += active
        out[k + 1], skin[k + 1] = p, phi
        if not active.any():
            out, skin = out[: k + 2], skin[: k + 2]
            break
    return np.ascontiguousarray(out.transpose(1, 0, 2)), np.ascontiguousarray(skin.T), counts, h


def _clump(cfg: HairstyleConfig, plan: _Plan, dense: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pull each strand toward its guide at the same arc length, by clump_strength x smoothstep(arc
    fraction): roots stay, tips gather. A strand's guide is the one whose centre line runs nearest to its own
    (summed squared distance at 8 arc stations), so clumps never pull strands across a part. Returns the clumped
    centre lines and the curl phases, shared within a clump (with a little jitter) so ringlets stay coherent."""
    m = dense.shape[1]
    stations = np.minimum(np.linspace(0, m - 1, 8).astype(np.int64)[None, :], counts[:, None] - 1)  # [S, 8]
    track = np.take_along_axis(dense, stations[..., None], axis=1).reshape(len(dense), -1)  # [S, 24]
    guide = track[plan.guides]  # [G, 24]
    gap = (track**2).sum(axis=1)[:, None] + (guide**2).sum(axis=1)[None, :] - 2.0 * track @ guide.T  # [S, G]
    owner = plan.guides[np.argmin(gap, axis=1)]
    index = np.minimum(np.arange(m)[None, :], counts[owner, None] - 1)  # the guide's vertex at the same arc
    target = dense[owner[:, None], index]  # [S, M, 3]
    frac = np.clip(np.arange(m)[None, :] / np.maximum(counts[:, None] - 1, 1), 0.0, 1.0)
    w = cfg.clump_strength * _smoothstep(frac)[..., None]
    phase = plan.phase[owner] + 0.3 * (plan.phase - np.pi)
    return dense + w * (target - dense), phase


def _curl(plan: _Plan, phase: np.ndarray, dense: np.ndarray, counts: np.ndarray, step: float) -> np.ndarray:
    """Wrap a helix around every centre line: offset r(s) (cos a u + sin a v), a = phase + 2 pi s / pitch,
    with (u, v) a parallel-transport frame of the centre line; r grows linearly over the plan's root ramp."""
    s, m, _ = dense.shape
    t = np.empty_like(dense)
    t[:, 1:-1] = dense[:, 2:] - dense[:, :-2]
    t[:, 0] = dense[:, 1] - dense[:, 0]
    t[:, -1] = dense[:, -1] - dense[:, -2]
    valid = np.arange(m)[None, :] < counts[:, None]
    t = _unit(t, fallback=_unit(t[:, :1]))  # past a strand's end (zero tangents): any unit vector will do
    u = np.empty_like(dense)
    helper = np.where(np.abs(t[:, 0, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    u[:, 0] = _unit(np.cross(t[:, 0], helper))
    for j in range(1, m):
        u[:, j] = _unit(
            u[:, j - 1] - np.einsum("ij,ij->i", u[:, j - 1], t[:, j])[:, None] * t[:, j], fallback=u[:, j - 1]
        )
    v = np.cross(t, u)
    arc = np.arange(m)[None, :] * step
    angle = phase[:, None] + 2.0 * np.pi * arc / plan.pitch[:, None]
    radius = plan.radius[:, None] * np.minimum(1.0, arc / plan.ramp) * valid
    offset = radius[..., None] * (np.cos(angle)[..., None] * u + np.sin(angle)[..., None] * v)
    curled = dense + offset
    last = np.take_along_axis(curled, (counts - 1)[:, None, None].repeat(3, axis=2), axis=1)
    return np.where(valid[..., None], curled, last)


def _push_outside(
    positions: np.ndarray, want: np.ndarray, field: "_HeadField", check: np.ndarray | None = None
) -> np.ndarray:
    """Move non-root vertices closer to the skin than `want` [S, M] m out to it along the distance gradient
    (a few passes, for the gradient's curvature). positions [S, M, 3] m; check [S, M] bool limits the
    vertices looked at (default all but the roots)."""
    s, m, _ = positions.shape
    check = np.ones((s, m), dtype=bool) if check is None else check.copy()
    check[:, 0] = False
    rows, cols = np.nonzero(check)
    p = positions.copy()
    pts = p[rows, cols]
    goal = np.broadcast_to(want, (s, m))[rows, cols] + _PUSH_EPS_M
    for _ in range(_PUSH_PASSES):
        close = np.flatnonzero(field.sdf(pts) < goal - _PUSH_EPS_M)
        if len(close) == 0:
            break
        phi, grad = field.sample(pts[close])
        pts[close] += np.maximum(goal[close] - phi, 0.0)[:, None] * grad
    p[rows, cols] = pts
    return p


def clearance(arc: np.ndarray, standoff: float) -> np.ndarray:
    """The guarantee: least skin distance of a vertex at arc length `arc` from its root, m: half its arc
    near the root (strands leave the scalp at an angle), `standoff` beyond."""
    return np.minimum(standoff, 0.5 * np.asarray(arc))


# ---------------------------------------------------------------------------------------------------------
class _HeadField:
    """The head's signed distance and its unit gradient, one trilinear lookup for both. The distance is the
    same grid and interpolation as `HeadModel.sdf`, so the guarantees hold against it exactly."""

    def __init__(self, head: HeadModel):
        grid = head.sdf_grid.astype(np.float64)
        grad = np.stack(np.gradient(grid, head.voxel), axis=-1)
        grad /= np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)
        self.table = np.concatenate([grid[..., None], grad], axis=-1).reshape(-1, 4)  # [nx*ny*nz, 4]
        self.distance = grid.reshape(-1)
        self.origin, self.voxel = head.origin, head.voxel
        self.upper = np.array(grid.shape) - 1.000001
        ny, nz = grid.shape[1], grid.shape[2]
        self.strides = np.array([ny * nz, nz, 1])
        corners = np.array([[dx, dy, dz] for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])  # [8, 3]
        self.corner_offsets = corners @ self.strides  # same order as the weights in _cells

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices [P, 8] of the 8 grid nodes around each point and their trilinear weights [P, 8]."""
        g = np.clip((points - self.origin) / self.voxel, 0.0, self.upper)
        i = np.floor(g)
        f = g - i
        wx, wy, wz = (np.stack([1.0 - f[:, a], f[:, a]], axis=1) for a in range(3))  # [P, 2] each
        w = (wx[:, :, None, None] * wy[:, None, :, None] * wz[:, None, None, :]).reshape(-1, 8)
        return (i.astype(np.int64) @ self.strides)[:, None] + self.corner_offsets, w

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """points [P, 3] m -> signed distance [P] m."""
        index, w = self._cells(points)
        return np.einsum("pk,pk->p", self.distance[index], w)

    def sample(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """points [P, 3] m -> (signed distance [P] m, unit outward gradient [P, 3])."""
        index, w = self._cells(points)
        out = np.einsum("pkc,pk->pc", self.table[index], w)
        return out[:, 0], _unit(out[:, 1:], fallback=np.array([0.0, 0.0, 1.0]))


@functools.cache
def _head_field() -> _HeadField:
    return _HeadField(default_head())


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    if fallback is None:
        return v / np.maximum(n, 1e-12)
    return np.where(n > 1e-9, v / np.maximum(n, 1e-12), np.broadcast_to(fallback, v.shape))


def _tangential(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    return v - np.einsum("ij,ij->i", v, normal)[:, None] * normal


def _toward(target: np.ndarray, p: np.ndarray) -> np.ndarray:
    return _unit(target - p)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
