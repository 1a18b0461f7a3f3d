"""Stroke -> checked joint trajectory: the one function executors consume (`plan_stroke`).

A planned trajectory has four rest-to-rest parts (`JointTrajectory.segments` labels):

    approach  free-space joint move (straight line in joint space) from the start configuration to the
              pre-stroke pose: the stroke's first tool pose backed off `approach_m` along its axis
    descent   Cartesian, along the tool axis onto the first stroke pose, at `approach_speed_m_s`
    stroke    the stroke's poses at the stroke's own timing (`Stroke.times`, i.e. its duration), with a
              jerk-limited start and stop; where its path turns by more than `corner_deg` (a scalp stroke's
              put-down and lift-off along the normal) it is cut into pieces, each from rest to rest
    retreat   Cartesian, back off `approach_m` along the last pose's axis

The arm stops between parts and pieces (the tool path has corners there). IK (`ik.StrokeIK`) tracks all Cartesian
sub-targets from the start configuration; timing (`timing`) is Ruckig; then every safety rule (`safety`) runs
on the sampled result, together with three planning checks: the IK residuals and how far the sampled tool tip
strays from the commanded Cartesian path (`path_tracking`). `plan_stroke` raises `UnreachablePose` when IK
fails and, unless `raise_on_violation=False`, `SafetyViolation` when any check fails; the returned
`CheckedTrajectory` carries the report, and executors refuse one that failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError, UnreachablePose
from hairbot.head import HeadModel, default_head
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.ik import IKConfig, StrokeIK, interpolate_poses
from hairbot.robot.kinematics import tool_tip_and_axis
from hairbot.robot.model import RobotModel, default_robot
from hairbot.robot.safety import (
    CheckResult,
    SafetyConfig,
    SafetyReport,
    arm_geometry,
    check_trajectory,
    head_distance,
    make_check,
)
from hairbot.robot.timing import (
    JointLimits,
    JointTrajectory,
    TimingConfig,
    concatenate,
    move_at_rest,
    time_path,
    verify_limits,
)
from hairbot.stroke import Stroke

SEGMENTS = ("approach", "descent", "stroke", "retreat")


@dataclass(kw_only=True)
class PlanConfig:
    """Everything `plan_stroke` needs besides the stroke and the start configuration."""

    ik: IKConfig = field(default_factory=IKConfig)
    """Inverse kinematics settings."""
    timing: TimingConfig = field(default_factory=TimingConfig)
    """Control rate and timing limits."""
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    """Safety rules."""
    approach_m: float = 0.08
    """The tool arrives at the first pose and leaves the last one along its axis over this distance (beyond
    the safety layer's near-head distance, so the faster free-space move ends away from the head)."""
    approach_speed_m_s: float = 0.08
    """Tip speed of the descent and the retreat."""
    corner_deg: float = 30.0
    """The arm stops at a stroke pose where the tip path turns by more than this (`stroke_corners`)."""
    tracking_tolerance_m: float = 0.002
    """The sampled tool tip may stray at most this far from the commanded Cartesian path."""
    fit_speed_cap: bool = True
    """Slow a segment down (uniformly in time) until its tool points near the head move at most 90 % of
    `safety.max_tool_speed_near_head_m_s`; the factor is reported in `CheckedTrajectory.timing_info`. Off: a
    too-fast stroke fails the tool_speed_near_head rule instead."""

    def validate(self) -> None:
        self.ik.validate()
        self.timing.validate()
        self.safety.validate()
        if not (math.isfinite(self.approach_m) and 0.005 <= self.approach_m <= 0.3):
            raise ConfigError(f"PlanConfig.approach_m: expected in [0.005, 0.3] m, got {self.approach_m}")
        if not (math.isfinite(self.approach_speed_m_s) and 0.0 < self.approach_speed_m_s <= 0.15):
            raise ConfigError(
                f"PlanConfig.approach_speed_m_s: expected in (0, 0.15] m/s, got {self.approach_speed_m_s}"
            )
        if not (math.isfinite(self.corner_deg) and 0.0 < self.corner_deg < 180.0):
            raise ConfigError(f"PlanConfig.corner_deg: expected in (0, 180) degrees, got {self.corner_deg}")
        if not (math.isfinite(self.tracking_tolerance_m) and self.tracking_tolerance_m > 0):
            raise ConfigError(f"PlanConfig.tracking_tolerance_m: expected > 0, got {self.tracking_tolerance_m}")


@dataclass(frozen=True)
class CheckedTrajectory:
    """A sampled joint trajectory with its safety report and the frames it was planned in."""

    trajectory: JointTrajectory
    report: SafetyReport
    T_head_base: np.ndarray  # [4, 4] the arm base in the head frame
    T_flange_tip: np.ndarray  # [4, 4] the tool tip in the flange frame
    tool_tip_head: np.ndarray  # [T, 3] m, tool tip per sample, head frame
    tool_axis_head: np.ndarray  # [T, 3] unit, tool axis (tip -> flange) per sample, head frame
    stroke: Stroke
    q_start: np.ndarray  # [6] rad
    ik_iterations: int = 0
    timings_s: dict = field(default_factory=dict)  # wall time of the planning stages
    timing_info: dict = field(default_factory=dict)  # per segment: speed, ramp_s, stretch (> 1: slowed down)

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    @property
    def q(self) -> np.ndarray:
        return self.trajectory.q

    @property
    def passed(self) -> bool:
        return self.report.passed

    def segment(self, label: str) -> slice:
        for s in self.trajectory.segments:
            if s.label == label:
                return slice(s.start, s.stop)
        raise KeyError(f"no segment {label!r}; have {[s.label for s in self.trajectory.segments]}")

    def to_json(self) -> dict:
        """The `hairbot execute --json` document (keys documented in hairbot/commands/execute.py)."""
        tr = self.trajectory
        return {
            "frame": "head",
            "joint_names": list(tr.joint_names),
            "rate_hz": tr.rate_hz,
            "duration_s": tr.duration_s,
            "T_head_base": self.T_head_base.tolist(),
            "T_flange_tip": self.T_flange_tip.tolist(),
            "t": tr.t.tolist(),
            "q": tr.q.tolist(),
            "segments": [{"label": s.label, "start": s.start, "stop": s.stop} for s in tr.segments],
            "passed": self.passed,
            "checks": self.report.to_json(),
            "timing": {k: dict(v) for k, v in self.timing_info.items()},
            "timings_s": dict(self.timings_s),
        }


class StrokePlanner:
    """Plans strokes on one robot model with one configuration (reuses its IK problem between calls)."""

    def __init__(
        self, robot: RobotModel | None = None, config: PlanConfig | None = None, head: HeadModel | None = None
    ):
        self.config = config or PlanConfig()
        self.config.validate()
        self.robot = robot or default_robot()
        self.head = head or default_head()
        self.ik = StrokeIK(self.robot, self.config.ik, self.head)

    def _near_head_tool_speed(self, q: np.ndarray, dt: float, stride: int = 1) -> float:
        """Largest speed of a tool point (tip, shaft, adapter, camera) within the near-head distance, m/s,
        over the sample pairs (k, k+1) for every `stride`-th k (the planner's estimate when stride > 1; the
        safety layer checks every sample)."""
        sc = self.config.safety
        k = np.arange(0, len(q) - 1, max(1, stride))
        pairs = np.stack([q[k], q[k + 1]], axis=1).reshape(-1, 6)  # [2K, 6]: (k, k+1) interleaved
        geo = arm_geometry(self.robot, pairs, (sc.point_spacing_m, sc.tool_point_spacing_m), tool_only=True)
        pts = np.concatenate([geo.points, geo.tip[:, None]], axis=1)  # [2K, P, 3]
        radius = np.concatenate([geo.radius, [0.0]])
        dist = (head_distance(self.head, pts) - radius).reshape(len(k), 2, -1)
        pts = pts.reshape(len(k), 2, *pts.shape[1:])
        speed = np.linalg.norm(pts[:, 1] - pts[:, 0], axis=-1) / dt  # [K, P]
        # 1 cm wider than the rule's zone: a subsampled path may skip the sample that just enters it.
        near = dist.min(axis=1) < sc.near_head_distance_m + (0.01 if stride > 1 else 0.0)
        return float(np.max(np.where(near, speed, 0.0), initial=0.0))

    def _speed_cap_ratio(self, q: np.ndarray, dt: float) -> float:
        """Near-head tool speed over 90 % of the cap (<= 1 passes; 0 when fit_speed_cap is off)."""
        if not self.config.fit_speed_cap:
            return 0.0
        return self._near_head_tool_speed(q, dt, stride=3) / (0.9 * self.config.safety.max_tool_speed_near_head_m_s)

    def _approach_move(self, q0: np.ndarray, q1: np.ndarray, limits: JointLimits, dt: float) -> tuple[tuple, dict]:
        """Free-space rest-to-rest move, slowed down uniformly until its tool points near the head respect 90 %
        of the near-head speed cap (a uniform time stretch by f divides every speed by f exactly)."""
        stretch = 1.0
        for _ in range(4):
            move = move_at_rest(q0, q1, limits.slowed(stretch), dt)
            ratio = self._speed_cap_ratio(move[0], dt)
            if ratio <= 1.0:
                break
            stretch *= ratio * 1.02
        return move, {"stretch": stretch, "limited_by": "speed cap" if stretch > 1 else ""}

    def plan(
        self,
        stroke: Stroke,
        q_start: np.ndarray,
        hair_force_n: np.ndarray | None = None,
        raise_on_violation: bool = True,
    ) -> CheckedTrajectory:
        cfg = self.config
        q_start = np.asarray(q_start, dtype=np.float64)
        if q_start.shape != (uf850.NUM_JOINTS,) or not np.isfinite(q_start).all():
            raise ConfigError(f"plan_stroke: expected q_start as 6 finite joint angles (rad), got {q_start!r}")
        t0 = time.perf_counter()

        # Cartesian path (head frame) as rest-to-rest pieces: descent, the stroke cut at its corners, retreat.
        tips, axes, times = stroke.tips, stroke.axes, stroke.times
        pre = tips[0] + cfg.approach_m * axes[0]
        post = tips[-1] + cfg.approach_m * axes[-1]
        step, angle = cfg.ik.max_step_m, cfg.ik.max_step_rad
        pieces = [_straight_piece("descent", pre, tips[0], axes[0], 0, step, angle, cfg.approach_speed_m_s)]
        cuts = stroke_corners(tips, math.radians(cfg.corner_deg))
        for a, b in zip(cuts[:-1], cuts[1:]):
            p_tips, p_axes, p_key, p_tau = interpolate_poses(
                tips[a : b + 1], axes[a : b + 1], step, angle, times=times[a : b + 1], smooth=True
            )
            pieces.append(_Piece("stroke", p_tips, p_axes, p_key + a, p_tau - p_tau[0], 1.0))
        pieces.append(
            _straight_piece("retreat", tips[-1], post, axes[-1], len(tips) - 1, step, angle, cfg.approach_speed_m_s)
        )
        # One list of IK sub-targets; consecutive pieces share their end pose.
        all_tips = np.concatenate([pieces[0].tips] + [p.tips[1:] for p in pieces[1:]])
        all_axes = np.concatenate([pieces[0].axes] + [p.axes[1:] for p in pieces[1:]])
        key = np.concatenate([pieces[0].key] + [p.key[1:] for p in pieces[1:]])
        dt_nominal = np.concatenate([[0.0]] + [np.diff(p.tau) / p.speed for p in pieces])
        starts = np.cumsum([0] + [len(p.tips) - 1 for p in pieces])  # piece i: sub-targets starts[i] .. starts[i+1]

        # IK.
        try:
            ik = self.ik.solve(q_start, all_tips, all_axes, dt_nominal, key)
        except UnreachablePose as exc:
            raise UnreachablePose(
                exc.index, exc.residual, _phase_of(exc, pieces, starts, key) + str(exc).split(": ", 1)[-1]
            ) from None
        t1 = time.perf_counter()

        # Timing.
        tc = cfg.timing
        dt = tc.dt
        stroke_limits = tc.stroke_limits()
        free_limits = tc.free_space_limits()
        parts = []
        piece_info: dict[str, list[dict]] = {}
        timing_info = {}
        if np.abs(ik.q[0] - q_start).max() > 1e-9:
            approach, timing_info["approach"] = self._approach_move(q_start, ik.q[0], free_limits, dt)
            parts.append(("approach", *approach))
        for i, p in enumerate(pieces):
            *move, info = time_path(
                ik.q[starts[i] : starts[i + 1] + 1],
                p.tau,
                p.speed,
                tc.ramp_s,
                stroke_limits,
                dt,
                speed_ratio=lambda qq: self._speed_cap_ratio(qq, dt),
            )
            parts.append((p.label, *move))
            piece_info.setdefault(p.label, []).append(info)
        for label, infos in piece_info.items():
            slowest = max(infos, key=lambda d: d["stretch"])
            timing_info[label] = slowest if len(infos) == 1 else {**slowest, "pieces": infos}
        traj = concatenate(parts, tc.rate_hz)
        check_limits = stroke_limits if tc.limit_scale >= tc.free_space_scale else free_limits
        verify_limits(traj.q, traj.qd, traj.qdd, check_limits, dt)
        traj.freeze()
        t2 = time.perf_counter()

        # Checks.
        T_hb = self.robot.T_head_base
        tip_b, axis_b = tool_tip_and_axis(uf850.dh_flange_pose(traj.q), self.robot.T_flange_tip)
        tip_h = tip_b @ T_hb[:3, :3].T + T_hb[:3, 3]
        axis_h = axis_b @ T_hb[:3, :3].T
        planning = [
            make_check(
                "ik_position_residual",
                float(ik.position_error_m.max()),
                cfg.ik.position_tolerance_m,
                "m",
                "max",
                None,
                "largest tip residual over all IK sub-targets",
            ),
            make_check(
                "ik_axis_residual",
                float(ik.axis_error_rad.max()),
                cfg.ik.axis_tolerance_rad,
                "rad",
                "max",
                None,
                "largest tool-axis residual over all IK sub-targets",
            ),
            _tracking_check(traj, tip_h, all_tips, cfg.tracking_tolerance_m),
        ]
        report = check_trajectory(
            traj.t, traj.q, traj.qd, traj.qdd, self.robot, cfg.safety, self.head, hair_force_n=hair_force_n
        )
        report = SafetyReport(checks=planning + report.checks)
        t3 = time.perf_counter()
        for a in (tip_h, axis_h):
            a.setflags(write=False)
        result = CheckedTrajectory(
            trajectory=traj,
            report=report,
            T_head_base=T_hb.copy(),
            T_flange_tip=self.robot.T_flange_tip,
            tool_tip_head=tip_h,
            tool_axis_head=axis_h,
            stroke=stroke,
            q_start=q_start.copy(),
            ik_iterations=ik.iterations,
            timings_s={"ik": t1 - t0, "timing": t2 - t1, "safety": t3 - t2, "total": t3 - t0},
            timing_info=timing_info,
        )
        if raise_on_violation:
            report.raise_if_failed()
        return result


@dataclass(frozen=True)
class _Piece:
    """One rest-to-rest Cartesian piece of a plan: IK sub-targets and their path parameter (metres along the
    axis for a descent or retreat, the stroke's own clock for a stroke piece) run at `speed` units per second."""

    label: str
    tips: np.ndarray  # [M, 3] m, head frame
    axes: np.ndarray  # [M, 3] unit
    key: np.ndarray  # [M] the stroke pose each sub-target leads to
    tau: np.ndarray  # [M] from 0
    speed: float


def _straight_piece(
    label: str,
    start: np.ndarray,
    end: np.ndarray,
    axis: np.ndarray,
    key: int,
    step: float,
    angle: float,
    speed_m_s: float,
) -> _Piece:
    """A straight move of the tip at a fixed axis (along the axis needs fewer IK sub-targets than a curve)."""
    tips, axes, _, _ = interpolate_poses(np.stack([start, end]), np.stack([axis, axis]), 2 * step, angle)
    return _Piece(label, tips, axes, np.full(len(tips), key), np.linalg.norm(tips - tips[0], axis=1), speed_m_s)


def stroke_corners(tips: np.ndarray, max_turn_rad: float) -> list[int]:
    """Pose indices at which a stroke is cut into rest-to-rest pieces: both ends and every pose where the tip
    path turns by more than `max_turn_rad` (e.g. where a scalp stroke's put-down along the normal meets its
    arc). A spline through such a corner bulges out and turns the joints back and forth; the jerk limit then
    slows the whole stroke several-fold, while stopping at the corner costs one short ramp."""
    d = np.diff(np.asarray(tips, dtype=np.float64), axis=0)
    n = np.linalg.norm(d, axis=1)
    cuts = [0]
    for k in range(1, len(tips) - 1):
        if n[k - 1] > 1e-9 and n[k] > 1e-9:
            turn = math.acos(float(np.clip(d[k - 1] @ d[k] / (n[k - 1] * n[k]), -1.0, 1.0)))
            if turn > max_turn_rad:
                cuts.append(k)
    return cuts + [len(tips) - 1]


def _phase_of(exc: UnreachablePose, pieces: list[_Piece], starts: np.ndarray, key: np.ndarray) -> str:
    """'while ...: ' naming the part of the plan in which IK failed (from the sub-target index, when known)."""
    i = getattr(exc, "sub_target", None)
    if i is None:
        return ""
    if i == 0:
        return "reaching the pre-stroke pose (pose 0 backed off along its axis) from the start configuration: "
    label = pieces[min(int(np.searchsorted(starts, i, side="left")) - 1, len(pieces) - 1)].label
    return {"descent": "descending onto pose 0: ", "stroke": f"tracking the stroke toward pose {key[i]}: "}.get(
        label, f"retreating from pose {key[i]}: "
    )


def _tracking_check(traj: JointTrajectory, tip_h: np.ndarray, path: np.ndarray, tol: float) -> CheckResult:
    """Largest distance from a sampled tool tip (Cartesian segments) to the commanded polyline. Each sample is
    measured against the segments around its 3 nearest path vertices (the path is sampled densely, 1 cm)."""
    from scipy.spatial import cKDTree

    rows = np.concatenate([np.arange(s.start, s.stop) for s in traj.segments if s.label != "approach"])
    p = tip_h[rows]
    _, near = cKDTree(path).query(p, k=min(3, len(path)))
    near = np.atleast_2d(near.T).T
    seg = np.clip(np.concatenate([near - 1, near], axis=1), 0, len(path) - 2)  # [N, 6] candidate segments
    a, b = path[seg], path[seg + 1]
    ab = b - a
    u = np.clip(((p[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
    d = np.linalg.norm(p[:, None] - (a + u[..., None] * ab), axis=-1).min(axis=1)
    k = int(np.argmax(d))
    return make_check(
        "path_tracking", float(d[k]), tol, "m", "max", int(rows[k]), "sampled tool tip to the commanded Cartesian path"
    )


_PLANNERS: dict[tuple[int, str], StrokePlanner] = {}


def plan_stroke(
    stroke: Stroke,
    q_start: np.ndarray | None = None,
    *,
    robot: RobotModel | None = None,
    config: PlanConfig | None = None,
    hair_force_n: np.ndarray | None = None,
    raise_on_violation: bool = True,
) -> CheckedTrajectory:
    """Plan a stroke from q_start (default: the `home` keyframe) into a checked joint trajectory.

    Raises UnreachablePose (IK failed; names the stroke pose index and the residual) or, when
    raise_on_violation, SafetyViolation (names the rule, the sample and the value). Planners are cached per
    (robot, config) so repeated calls reuse the IK problem."""
    robot = robot or default_robot()
    config = config or PlanConfig()
    cache_key = (id(robot), repr(config))
    planner = _PLANNERS.get(cache_key)
    if planner is None:
        if len(_PLANNERS) > 8:
            _PLANNERS.clear()
        planner = _PLANNERS[cache_key] = StrokePlanner(robot, config)
    q0 = robot.home_q if q_start is None else q_start
    return planner.plan(stroke, q0, hair_force_n=hair_force_n, raise_on_violation=raise_on_violation)
