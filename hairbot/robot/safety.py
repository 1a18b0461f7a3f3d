"""The safety layer: every rule a trajectory must pass before any executor may run it.

`check_trajectory` evaluates all rules on the sampled joint trajectory (it recomputes the arm's geometry from
`q` with the batched DH formula; it trusts nothing the planner computed) and returns a `SafetyReport` listing
each rule with pass/fail, its worst value, the limit and the sample; `SafetyReport.raise_if_failed` raises
`SafetyViolation(rule, sample, value, limit, unit)` for the first failure. Executors refuse trajectories whose
report failed (`executors.Executor.execute`).

Geometry: every collision shape of the arm, the tool and the camera (capsules and cylinders along their axis,
boxes and spheres by their bounding sphere) is sampled at points `point_spacing_m` apart (the tool's at
`tool_point_spacing_m`), each point carrying the shape's radius plus half the spacing. Distances are
1-Lipschitz, so a clearance that holds at the points holds for the whole shape: the checks are conservative.
Distances to the head use `hairbot.head`'s signed distance grid (exact to the mesh).

Rules (defaults in `SafetyConfig`, all distances in the head frame):
- joint_position: inside the joint limits by `joint_limit_margin_rad`.
- joint_velocity / joint_acceleration / joint_jerk: finite differences of q (1st, 2nd, 3rd), which bound the
  true derivative's maximum from below, against `max_joint_*_fraction` of the arm's limits.
- rest_at_ends: velocity and acceleration zero at the first and last samples.
- workspace: the tool tip inside the box `workspace_min_head`..`workspace_max_head`.
- table_clearance: every arm link (2..6), the tool and the camera at least `min_table_clearance_m` above the
  table.
- eye_keepout: no point of the arm, tool or camera (tip included) within `hairbot.head.EYE_RADIUS +
  eye_margin_m` of an eye centre.
- face_keepout: no such point within `face_margin_m` (0.02 m) of the face, wherever its nearest head point is
  (a comb over the scalp at the hairline is measured to the forehead and the temples, not to the scalp under
  it): the face is the head mesh's triangles with a corner labelled FACE or EYE by `hairbot.head.head_regions`
  (`FaceSurface`), the distance exact (point-triangle, `check_face_keepout`).
- tool_tip_in_head: the tip centre no deeper than `tip_penetration_allowance_m` inside the head.
- tool_shaft_clearance: the comb shaft, from `shaft_check_from_tip_m` above the tip to the adapter, outside the
  head (signed distance >= the shaft radius).
- link_head_clearance: the arm links, the adapter and the camera at least `min_link_head_clearance_m` from the
  head surface.
- self_clearance: the wrist, tool and camera at least `min_self_clearance_m` from the base, shoulder, upper
  arm and elbow, and the forearm from the base and shoulder (exact capsule-capsule distances).
- tool_speed_near_head: the speed of every tool point (tip, shaft, adapter, camera) that is within
  `near_head_distance_m` of the head surface at most `max_tool_speed_near_head_m_s` (0.15 m/s).
- tool_speed: the same points anywhere at most `max_tool_speed_m_s`.
- hair_force: when a per-sample hair reaction force is given (from the simulator or a force sensor), its
  magnitude at most `max_hair_force_n`. ISO/TS 15066 (Annex A, quasi-static contact) allows 130 N on the skull
  and forehead and 65 N on the face; the default, 10 N, is well below both, and the tool is kept away from the
  face by face_keepout anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hairbot.errors import ConfigError
from hairbot.head import (
    EYE_CENTERS,
    EYE_RADIUS,
    HeadModel,
    HeadRegion,
    _point_triangle_distance,
    default_head,
)
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.geometry import (  # noqa: F401  (arm_geometry, head_distance: re-exported)
    TOOL_SHAPES,
    ArmGeometry,
    arm_geometry,
    head_distance,
    segment_distance,
    self_pairs,
    sqdist,
)
from hairbot.robot.model import RobotModel
from hairbot.robot.safety_report import CheckResult, SafetyReport, make_check  # noqa: F401  (re-exported)
from hairbot.stroke import TOOL_RADIUS_M


@dataclass(kw_only=True)
class SafetyConfig:
    """Limits of the safety rules (see the module docstring for what each rule checks)."""

    joint_limit_margin_rad: float = 0.005
    """Samples must stay this far inside the joint limits."""
    max_joint_velocity_fraction: float = 0.5
    """Allowed fraction of the arm's max joint speed (uf850_constants.MAX_JOINT_VELOCITY)."""
    max_joint_acceleration_fraction: float = 0.5
    """Allowed fraction of the arm's max joint acceleration."""
    max_joint_jerk_fraction: float = 1.0
    """Allowed fraction of the arm's joint jerk (the controller's own default jerk, uf850_constants)."""
    workspace_min_head: tuple[float, float, float] = (-0.30, -0.35, -0.15)
    """Lower corner of the box the tool tip must stay in, head frame, m."""
    workspace_max_head: tuple[float, float, float] = (0.30, 0.35, 0.45)
    """Upper corner of that box, head frame, m."""
    min_table_clearance_m: float = 0.02
    """Links 2-6, tool and camera stay this far above the table top."""
    eye_margin_m: float = 0.03
    """Keep-out sphere radius around each eye centre = EYE_RADIUS (18 mm) + this."""
    face_margin_m: float = 0.02
    """Every point of the arm, tool and camera (its radius off) stays this far from the face surface (the mesh
    triangles with a FACE or EYE corner), m, wherever its nearest head point is. 0: may touch the face."""
    tip_penetration_allowance_m: float = 0.0
    """The tool tip centre may be at most this deep inside the head surface (0: on or outside it)."""
    shaft_check_from_tip_m: float = 0.03
    """The shaft is checked against the head from this far above the tip (the tip itself may touch)."""
    min_link_head_clearance_m: float = 0.01
    """Arm links, adapter and camera stay this far from the head surface."""
    min_self_clearance_m: float = 0.01
    """The wrist, tool and camera stay this far from the base, shoulder, upper arm and elbow (and the forearm
    from the base and shoulder): exact capsule-capsule distances."""
    near_head_distance_m: float = 0.05
    """A tool point this close to the head surface is 'near the head' for the speed cap."""
    max_tool_speed_near_head_m_s: float = 0.15
    """Speed cap of the tool near the head."""
    max_tool_speed_m_s: float = 0.5
    """Speed cap of the tool anywhere."""
    max_hair_force_n: float = 10.0
    """Hair reaction force limit (ISO/TS 15066 allows 130 N skull, 65 N face; see the module docstring)."""
    point_spacing_m: float = 0.02
    """Spacing of the points sampled along each collision capsule's axis. Every point's radius is inflated by
    half the spacing, so a rule that passes on the points also passes on the whole capsule (distances are
    1-Lipschitz)."""
    tool_point_spacing_m: float = 0.01
    """The same for the tool's shapes (the comb shaft may pass close to the scalp)."""

    def validate(self) -> None:
        nonneg = (
            "joint_limit_margin_rad",
            "min_table_clearance_m",
            "eye_margin_m",
            "face_margin_m",
            "tip_penetration_allowance_m",
            "shaft_check_from_tip_m",
            "min_link_head_clearance_m",
            "min_self_clearance_m",
            "near_head_distance_m",
        )
        for name in nonneg:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"SafetyConfig.{name}: expected a finite number >= 0, got {value!r}")
        for name in ("max_joint_velocity_fraction", "max_joint_acceleration_fraction", "max_joint_jerk_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ConfigError(f"SafetyConfig.{name}: expected in (0, 1], got {value!r}")
        for name in ("max_tool_speed_near_head_m_s", "max_tool_speed_m_s", "max_hair_force_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"SafetyConfig.{name}: expected a finite number > 0, got {value!r}")
        lo, hi = np.asarray(self.workspace_min_head, float), np.asarray(self.workspace_max_head, float)
        if lo.shape != (3,) or hi.shape != (3,) or not (lo < hi).all():
            raise ConfigError(
                f"SafetyConfig.workspace_min_head/max_head: expected 3 numbers each with min < max, "
                f"got {self.workspace_min_head} / {self.workspace_max_head}"
            )
        for name in ("point_spacing_m", "tool_point_spacing_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.001 <= value <= 0.05):
                raise ConfigError(f"SafetyConfig.{name}: expected in [0.001, 0.05] m, got {value!r}")


def _argmin2(a: np.ndarray) -> tuple[int, int]:
    k, p = np.unravel_index(int(np.argmin(a)), a.shape)
    return int(k), int(p)


def _argmax2(a: np.ndarray) -> tuple[int, int]:
    k, p = np.unravel_index(int(np.argmax(a)), a.shape)
    return int(k), int(p)


def check_hair_force(force_n: np.ndarray | None, config: SafetyConfig) -> CheckResult:
    """The hair reaction force rule. force_n: [T] magnitudes or [T, 3] vectors, N; None -> skipped."""
    if force_n is None:
        return CheckResult(
            rule="hair_force",
            passed=True,
            value=None,
            limit=config.max_hair_force_n,
            unit="N",
            bound="max",
            detail="no force data given",
            skipped=True,
        )
    f = np.asarray(force_n, dtype=np.float64)
    if f.ndim == 2 and f.shape[1] == 3:
        f = np.linalg.norm(f, axis=1)
    if f.ndim != 1 or len(f) == 0:
        raise ConfigError(f"check_hair_force: expected forces of shape [T] or [T, 3], got {np.shape(force_n)}")
    if not np.isfinite(f).all():
        k = int(np.argmax(~np.isfinite(f)))
        return CheckResult(
            rule="hair_force",
            passed=False,
            value=math.inf,
            limit=config.max_hair_force_n,
            unit="N",
            bound="max",
            sample=k,
            detail="non-finite force sample",
        )
    k = int(np.argmax(f))
    return make_check("hair_force", f[k], config.max_hair_force_n, "N", "max", k)


def check_trajectory(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    robot: RobotModel,
    config: SafetyConfig | None = None,
    head: HeadModel | None = None,
    hair_force_n: np.ndarray | None = None,
) -> SafetyReport:
    """Evaluate every safety rule on a sampled joint trajectory (t [T] s, q/qd/qdd [T, 6]). -> SafetyReport."""
    config = config or SafetyConfig()
    config.validate()
    head = head or default_head()
    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != uf850.NUM_JOINTS or len(q) < 4 or t.shape != (len(q),):
        raise ConfigError(f"check_trajectory: expected t [T] and q [T, 6] with T >= 4, got {t.shape}, {q.shape}")
    dt = float(np.diff(t).mean())
    if np.abs(np.diff(t) - dt).max() > 1e-9 * max(1.0, t[-1]):
        raise ConfigError("check_trajectory: samples must be uniformly spaced in time")
    checks: list[CheckResult] = []

    # Joints.
    lo, hi = uf850.JOINT_LOWER + config.joint_limit_margin_rad, uf850.JOINT_UPPER - config.joint_limit_margin_rad
    margin = np.minimum(q - lo, hi - q)  # [T, 6]
    k, j = _argmin2(margin)
    checks.append(
        make_check(
            "joint_position",
            margin[k, j],
            0.0,
            "rad",
            "min",
            k,
            f"{uf850.JOINT_NAMES[j]} margin to its limit (incl. {config.joint_limit_margin_rad} rad)",
        )
    )
    for rule, order, limit in (
        ("joint_velocity", 1, uf850.MAX_JOINT_VELOCITY * config.max_joint_velocity_fraction),
        ("joint_acceleration", 2, uf850.MAX_JOINT_ACCELERATION * config.max_joint_acceleration_fraction),
        ("joint_jerk", 3, uf850.MAX_JOINT_JERK * config.max_joint_jerk_fraction),
    ):
        deriv = np.diff(q, n=order, axis=0) / dt**order
        ratio = np.abs(deriv) / limit
        k, j = _argmax2(ratio)
        # 1e-6 relative slack for round-off: the finite differences of an exact limit-riding profile.
        unit = ("rad/s", "rad/s^2", "rad/s^3")[order - 1]
        checks.append(
            make_check(
                rule,
                abs(deriv[k, j]),
                limit[j] * (1 + 1e-6),
                unit,
                "max",
                k,
                f"{uf850.JOINT_NAMES[j]}, finite difference",
            )
        )
    rest = max(np.abs(qd[0]).max(), np.abs(qd[-1]).max(), np.abs(qdd[0]).max(), np.abs(qdd[-1]).max())
    checks.append(
        make_check(
            "rest_at_ends", rest, 1e-9, "rad/s | rad/s^2", "max", None, "|qd| and |qdd| at the first and last samples"
        )
    )

    # Geometry.
    geo = arm_geometry(robot, q, (config.point_spacing_m, config.tool_point_spacing_m))
    names = geo.names
    lo_ws, hi_ws = np.asarray(config.workspace_min_head), np.asarray(config.workspace_max_head)
    outside = np.maximum(np.maximum(lo_ws - geo.tip, geo.tip - hi_ws), 0.0).max(axis=1)
    k = int(np.argmax(outside))
    checks.append(make_check("workspace", outside[k], 0.0, "m", "max", k, "tool tip distance outside the box"))

    T_wh = robot.T_world_head
    z_world = geo.points @ T_wh[2, :3] + T_wh[2, 3]  # [T, P]
    table_top = _table_top_z(robot)
    movable = geo.link >= 2
    clearance = z_world[:, movable] - geo.radius[movable] - table_top
    k, p = _argmin2(clearance)
    checks.append(
        make_check(
            "table_clearance",
            clearance[k, p],
            config.min_table_clearance_m,
            "m",
            "min",
            k,
            names[geo.shape[movable][p]],
        )
    )

    all_pts, all_r, all_names = _with_tip(geo)  # [T, P+1, 3], [P+1], P+1 names
    eye_d = np.sqrt(np.minimum(*(sqdist(all_pts, c) for c in EYE_CENTERS))) - all_r
    k, p = _argmin2(eye_d)
    checks.append(
        make_check(
            "eye_keepout",
            eye_d[k, p],
            EYE_RADIUS + config.eye_margin_m,
            "m",
            "min",
            k,
            f"{all_names[p]} to the nearest eye centre",
        )
    )

    dist = head_distance(head, all_pts) - all_r  # [T, P+1] surface clearance
    checks.append(check_face_keepout(all_pts, all_r, config, head, all_names, dist))

    tip_sdf = dist[:, -1] + TOOL_RADIUS_M
    k = int(np.argmin(tip_sdf))
    checks.append(
        make_check(
            "tool_tip_in_head",
            tip_sdf[k],
            -config.tip_penetration_allowance_m,
            "m",
            "min",
            k,
            "signed distance of the tip centre to the head surface",
        )
    )

    shaft = np.isfinite(geo.dist_from_tip) & (geo.dist_from_tip >= config.shaft_check_from_tip_m)
    shaft_d = dist[:, :-1][:, shaft]
    k, p = _argmin2(shaft_d)
    checks.append(
        make_check(
            "tool_shaft_clearance",
            shaft_d[k, p],
            0.0,
            "m",
            "min",
            k,
            f"comb shaft {geo.dist_from_tip[shaft][p] * 100:.0f} cm from the tip",
        )
    )

    tool_ids = {i for i, n in enumerate(names) if n in TOOL_SHAPES}
    is_tool = np.array([s in tool_ids for s in geo.shape])
    links = ~is_tool & (geo.link >= 1)
    link_d = dist[:, :-1][:, links]
    others = [names[s] for s in geo.shape[links]]
    non_shaft_tool = is_tool & ~np.isfinite(geo.dist_from_tip)
    link_d = np.concatenate([link_d, dist[:, :-1][:, non_shaft_tool]], axis=1)
    others += [names[s] for s in geo.shape[non_shaft_tool]]
    k, p = _argmin2(link_d)
    checks.append(
        make_check("link_head_clearance", link_d[k, p], config.min_link_head_clearance_m, "m", "min", k, others[p])
    )

    # Tool speed: every tool point (shaft samples, adapter, camera, tip).
    tool_cols = np.concatenate([np.flatnonzero(is_tool), [all_pts.shape[1] - 1]])
    tool_pts = all_pts[:, tool_cols]
    speed = np.sqrt(sqdist(np.diff(tool_pts, axis=0), np.zeros(3))) / dt  # [T-1, Q]
    near = np.minimum(dist[:-1, tool_cols], dist[1:, tool_cols]) < config.near_head_distance_m
    near_speed = np.where(near, speed, 0.0)
    k, p = _argmax2(near_speed)
    tool_names = [all_names[c] for c in tool_cols]
    checks.append(
        make_check(
            "tool_speed_near_head",
            near_speed[k, p],
            config.max_tool_speed_near_head_m_s,
            "m/s",
            "max",
            k,
            f"{tool_names[p]} within {config.near_head_distance_m * 100:.0f} cm of the head",
        )
    )
    k, p = _argmax2(speed)
    checks.append(make_check("tool_speed", speed[k, p], config.max_tool_speed_m_s, "m/s", "max", k, tool_names[p]))

    checks.append(_self_clearance(robot, q, config))
    checks.append(check_hair_force(hair_force_n, config))
    return SafetyReport(checks=checks)


def _with_tip(geo: ArmGeometry) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The geometry's points with the tool tip appended: (points [T, P+1, 3] m, radii [P+1] m, names)."""
    points = np.concatenate([geo.points, geo.tip[:, None]], axis=1)
    radius = np.concatenate([geo.radius, [TOOL_RADIUS_M]])
    return points, radius, [geo.names[s] for s in geo.shape] + ["tool_tip"]


def _self_clearance(robot: RobotModel, q: np.ndarray, config: SafetyConfig) -> CheckResult:
    """Smallest capsule-capsule distance (minus both radii) between the link groups of SELF_PAIRS."""
    links, l0, l1, pi, pj, radii, half = self_pairs(robot)
    if len(pi) == 0:
        return CheckResult(
            rule="self_clearance",
            passed=True,
            value=None,
            limit=config.min_self_clearance_m,
            unit="m",
            bound="min",
            detail="no shape pairs",
            skipped=True,
        )
    T_links = np.concatenate([np.broadcast_to(np.eye(4), (len(q), 1, 4, 4)), uf850.dh_link_poses(q)], axis=1)
    T = T_links[:, links]  # [T, S, 4, 4]
    R, t = T[..., :3, :3], T[..., :3, 3]
    e0 = (R @ l0[None, :, :, None])[..., 0] + t  # [T, S, 3], base frame
    e1 = (R @ l1[None, :, :, None])[..., 0] + t
    p0, p1, q0, q1 = e0[:, pi], e1[:, pi], e0[:, pj], e1[:, pj]  # [T, K, 3]
    # Lower bound from the segments' bounding spheres; the exact distance only where the bound is close.
    d = np.sqrt(sqdist(0.5 * (p0 + p1 - q0 - q1), np.zeros(3))) - half - radii  # [T, K]
    close = d < config.min_self_clearance_m + 0.05
    if close.any():
        d[close] = segment_distance(p0[close], p1[close], q0[close], q1[close]) - radii[np.nonzero(close)[1]]
    k, p = _argmin2(d)
    names = robot.collision_shapes
    exact = "" if close[k, p] else " (lower bound: all pairs farther than 6 cm)"
    return make_check(
        "self_clearance",
        d[k, p],
        config.min_self_clearance_m,
        "m",
        "min",
        k,
        f"{names[pi[p]].name} - {names[pj[p]].name}{exact}",
    )


FACE_REGIONS = (HeadRegion.FACE, HeadRegion.EYE)
"""Head regions the face keep-out measures to."""


@dataclass(frozen=True, eq=False)
class FaceSurface:
    """The face of a head mesh for the face keep-out: every triangle with a corner labelled FACE or EYE (a
    conservative cover of the labelled region: it reaches up to one edge, 3.5 mm on the shipped mesh, past the
    hairline), with a k-d tree of their corners. `FaceSurface.of(head)` builds it once per head."""

    triangles: np.ndarray  # [F, 3, 3] m, head frame
    corners: np.ndarray  # [V, 3] m, the triangles' corners
    incident: np.ndarray  # [V, K] int, the triangles at each corner (-1: padding)
    cover_m: float
    """Every point of a triangle lies within this of one of its corners, m (the longest edge / sqrt(3): for
    barycentric weights w, min_i |x - v_i|^2 <= sum_i w_i |x - v_i|^2 = sum_(i<j) w_i w_j |v_i - v_j|^2 <= L^2 / 3)."""
    lo: np.ndarray  # [3] m, bounding box of the triangles
    hi: np.ndarray  # [3] m
    tree: cKDTree

    @classmethod
    def of(cls, head: HeadModel) -> "FaceSurface | None":
        """The face of `head` (cached per head object); None when no vertex is labelled FACE or EYE."""
        cached = _FACE_SURFACES.get(id(head))
        if cached is not None and cached[0] is head:
            return cached[1]
        labelled = np.isin(head.vertex_regions, FACE_REGIONS)
        faces = head.faces[labelled[head.faces].any(axis=1)]  # [F, 3]
        surface = None
        if len(faces):
            used, local = np.unique(faces, return_inverse=True)
            local = local.reshape(faces.shape)
            corners = head.vertices[used].astype(np.float64)
            triangles = corners[local]
            edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=-1)  # [F, 3]
            owner = np.argsort(local.ravel(), kind="stable")
            count = np.bincount(local.ravel(), minlength=len(corners))
            slot = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
            incident = np.full((len(corners), int(count.max())), -1, dtype=np.int64)
            incident[local.ravel()[owner], slot] = owner // 3
            surface = cls(
                triangles=triangles,
                corners=corners,
                incident=incident,
                cover_m=float(edges.max()) / math.sqrt(3.0) + 1e-9,
                lo=corners.min(axis=0),
                hi=corners.max(axis=0),
                tree=cKDTree(corners),
            )
        if len(_FACE_SURFACES) > 8:
            _FACE_SURFACES.clear()
        _FACE_SURFACES[id(head)] = (head, surface)
        return surface

    def box_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from points [..., 3] m to the triangles' bounding box (0 inside): a lower bound. -> [...]."""
        p = np.asarray(points, dtype=np.float64)
        return np.linalg.norm(np.maximum(np.maximum(self.lo - p, p - self.hi), 0.0), axis=-1)

    def nearest_corner(self, points: np.ndarray, upper_m: float = math.inf) -> np.ndarray:
        """Distance from points [N, 3] m to the nearest triangle corner, m (inf beyond upper_m): an upper bound
        of the distance to the face, and that less `cover_m` a lower bound. -> [N]."""
        d, _ = self.tree.query(np.asarray(points, dtype=np.float64).reshape(-1, 3), distance_upper_bound=upper_m)
        return d

    def distance(self, points: np.ndarray, nearest: np.ndarray | None = None) -> np.ndarray:
        """Exact distance from points [N, 3] m to the face triangles, m, whatever the nearest head point is.
        nearest: `nearest_corner` of the points, when known (finite). -> [N].

        The closest face point y of p is at most `nearest` from p, and y's triangle has a corner within `cover_m`
        of y: the triangles at the corners within nearest + cover_m of p contain it."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if nearest is None:
            nearest = self.nearest_corner(p)
        out = np.full(len(p), np.inf)
        if len(p) == 0:
            return out
        balls = self.tree.query_ball_point(p, np.asarray(nearest) + self.cover_m)
        count = np.array([len(b) for b in balls])
        corner = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])
        owner = np.repeat(np.arange(len(p)), count)
        tri = self.incident[corner]  # [M, K]
        owner = np.repeat(owner, tri.shape[1])
        tri = tri.ravel()
        pair = np.unique(owner[tri >= 0] * len(self.triangles) + tri[tri >= 0])
        owner, tri = pair // len(self.triangles), pair % len(self.triangles)
        t = self.triangles[tri]
        np.minimum.at(out, owner, _point_triangle_distance(p[owner], t[:, 0], t[:, 1], t[:, 2]))
        return out


_FACE_SURFACES: dict[int, tuple[HeadModel, FaceSurface | None]] = {}


def check_face_keepout(
    points: np.ndarray,
    radius: np.ndarray,
    config: SafetyConfig,
    head: HeadModel | None = None,
    names: list[str] | None = None,
    head_clearance: np.ndarray | None = None,
) -> CheckResult:
    """The face keep-out rule: the least clearance (m) from the points' spheres to the face (`FaceSurface`)
    against `config.face_margin_m`, wherever their nearest head point is.

    points [T, P, 3] m head frame; radius [P] m; names [P] (for the detail); head_clearance [T, P] m: the points'
    signed distance to the head less their radius, when already computed. The value is exact (point-triangle
    distances) where some sphere comes within face_margin_m + 1 cm of the face; otherwise it is that band, a
    lower bound. A sphere's clearance to the face is at least its clearance to the head and to the face's
    bounding box, and at least its distance to the nearest face corner less `FaceSurface.cover_m`: only the
    spheres these bounds cannot settle are measured exactly."""
    head = head or default_head()
    band = config.face_margin_m + 0.01
    limit = config.face_margin_m
    face = FaceSurface.of(head)
    if face is None:
        return CheckResult(
            rule="face_keepout",
            passed=True,
            value=None,
            limit=limit,
            unit="m",
            bound="min",
            detail="the head mesh has no FACE or EYE vertex",
            skipped=True,
        )
    pts = np.asarray(points, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    if head_clearance is None:
        head_clearance = head_distance(head, pts) - r
    k_idx, p_idx = np.nonzero(head_clearance < band)
    near_box = face.box_distance(pts[k_idx, p_idx]) - r[p_idx] < band
    k_idx, p_idx = k_idx[near_box], p_idx[near_box]
    worst, where, who = band, None, ""
    if len(k_idx):
        q, rq = pts[k_idx, p_idx], r[p_idx]  # [N, 3], [N]
        corner = face.nearest_corner(q, band + float(rq.max()) + face.cover_m)  # [N], inf: clear of the band
        upper = corner - rq  # clearance <= this
        lower = upper - face.cover_m  # clearance >= this
        # Exact only where a sphere may beat the best upper bound (and the band).
        need = np.flatnonzero(lower < min(float(upper.min()), band))
        if len(need):
            clearance = face.distance(q[need], corner[need]) - rq[need]
            i = int(np.argmin(clearance))
            if clearance[i] < band:
                worst, where = float(clearance[i]), int(k_idx[need[i]])
                who = names[p_idx[need[i]]] if names is not None else f"point {p_idx[need[i]]}"
    if where is None:
        return make_check(
            "face_keepout",
            worst,
            limit,
            "m",
            "min",
            None,
            f"no point within {band * 100:.0f} cm of the face (lower bound)",
        )
    return make_check("face_keepout", worst, limit, "m", "min", where, f"{who} to the face surface")


def face_keepout(
    robot: RobotModel, q: np.ndarray, config: SafetyConfig | None = None, head: HeadModel | None = None
) -> CheckResult:
    """`check_face_keepout` on a joint trajectory q [T, 6] rad: every point of the arm, tool and camera (tip
    included, sampled as `check_trajectory` samples them) against `config.face_margin_m`."""
    config = config or SafetyConfig()
    geo = arm_geometry(robot, np.asarray(q, dtype=np.float64), (config.point_spacing_m, config.tool_point_spacing_m))
    points, radius, names = _with_tip(geo)
    return check_face_keepout(points, radius, config, head, names)


FACE_TOP_Z = 0.065
"""Highest point of the hairline (at the forehead: hairbot.head.hairline_z = 0.030 + 0.0575 - 0.0225), head frame."""
FACE_BOTTOM_Z = -0.125
"""Lowest face point (hairbot.head.head_regions: z > -0.125)."""


def _table_top_z(robot: RobotModel) -> float:
    m = robot.model
    try:
        g = m.geom("table").id
    except KeyError:
        return -math.inf
    return float(robot._static_data.geom_xpos[g][2] + m.geom_size[g][2])
