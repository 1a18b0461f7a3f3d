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
- face_keepout: no such point within `face_margin_m` of the face (surface points labelled FACE or EYE by
  `hairbot.head.head_regions`).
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

from hairbot.errors import ConfigError
from hairbot.head import EYE_CENTERS, EYE_RADIUS, HeadModel, HeadRegion, default_head, head_regions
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
    """Keep out of this distance from the face surface."""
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

    all_pts = np.concatenate([geo.points, geo.tip[:, None]], axis=1)  # [T, P+1, 3]
    all_r = np.concatenate([geo.radius, [TOOL_RADIUS_M]])
    all_names = [names[s] for s in geo.shape] + ["tool_tip"]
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
    checks.append(_face_check(head, all_pts, dist, all_r, all_names, config))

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


def _face_check(
    head: HeadModel, pts: np.ndarray, dist: np.ndarray, radius: np.ndarray, names: list[str], config: SafetyConfig
) -> CheckResult:
    """Smallest clearance to the face among points whose nearest head surface point is on the face (or an eye).
    Only points within a band of face_margin + 1 cm of the head, in front of the ears and below the highest
    hairline (the face's bounding region, enlarged by the band), are projected onto the surface; if none is on
    the face the value reported is the band, a lower bound."""
    band = config.face_margin_m + 0.01
    y, z = pts[..., 1], pts[..., 2]
    candidates = (dist < band) & (y > 0.02 - band) & (z < FACE_TOP_Z + band) & (z > FACE_BOTTOM_Z - band)
    worst, where, who = band, None, ""
    if candidates.any():
        k_idx, p_idx = np.nonzero(candidates)
        p = pts[k_idx, p_idx]
        sdf = dist[k_idx, p_idx] + radius[p_idx]
        surface = p - sdf[:, None] * head.sdf_gradient(p)
        region = head_regions(surface)
        face = (region == HeadRegion.FACE) | (region == HeadRegion.EYE)
        if face.any():
            i = int(np.argmin(np.where(face, dist[k_idx, p_idx], np.inf)))
            worst, where, who = float(dist[k_idx[i], p_idx[i]]), int(k_idx[i]), names[p_idx[i]]
    if where is None:
        return make_check(
            "face_keepout",
            worst,
            config.face_margin_m,
            "m",
            "min",
            None,
            f"no point within {band * 100:.0f} cm of the face (lower bound)",
        )
    return make_check("face_keepout", worst, config.face_margin_m, "m", "min", where, f"{who} to the face surface")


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
