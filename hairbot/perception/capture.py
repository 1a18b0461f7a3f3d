"""Capture poses: where the wrist D405 looks at the hair from, reached through the robot layer and joined into
one checked joint trajectory.

Viewpoints lie on a spherical cap around the head (`capture_directions`: a Fibonacci spiral over the cap,
ordered ring by ring in alternating azimuth direction so consecutive views are neighbours). A viewpoint is a
tool pose, since the IK (`hairbot.robot.ik.StrokeIK`) positions the tool: the tip `tip_radius_m` from the
head centre along the outward direction, the tool axis along it. The D405 sits 55 mm off the tool axis, tilted
20 degrees so its optical axis crosses the tool axis 16 mm beyond the tip (models/tool/comb.xml): it looks
at the head from about tip_radius + 0.14 m. The IK decides the free roll about the tool axis, so the camera
pose of a view is read back from the solved configuration by forward kinematics (`d405_optical` site).

`plan_capture` solves the views in order, each seeded from the previous one (a viewpoint the IK cannot reach
is reported and skipped), joins them by rest-to-rest joint moves (Ruckig, the free-space limits: the camera
stops at each view) from and back to the start configuration, and runs every safety rule on the result
(`hairbot.robot.safety.check_trajectory`). `sphere_poses` gives camera poses on the same cap without the
robot (for tests and for rendering when the arm is not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError, UnreachablePose
from hairbot.perception.cameras import look_at

CAMERA_SITE = "d405_optical"
"""The D405's optical frame in the combing scene (OpenCV convention; models/tool/comb.xml)."""


@dataclass(kw_only=True)
class CaptureConfig:
    """The viewpoints of one multi-view capture (head frame, m and degrees)."""

    views: int = 16
    """Number of viewpoints."""
    centre_m: tuple[float, float, float] = (0.0, 0.0, -0.04)
    """Point the viewpoints surround and look at (the head centre, lowered toward the hanging hair)."""
    tip_radius_m: float = 0.19
    """Distance of the tool tip from `centre_m` (outside the hair of every preset style)."""
    camera_radius_m: float = 0.33
    """Camera distance from `centre_m` for `sphere_poses` (about tip_radius_m + 0.14 m, as on the arm)."""
    elevation_deg: tuple[float, float] = (-10.0, 65.0)
    """Elevation range of the cap above the head's horizontal plane."""
    azimuth_deg: tuple[float, float] = (-180.0, 180.0)
    """Azimuth range about the head's z axis, from the face direction (+y) toward the subject's right (+x)."""

    def validate(self) -> "CaptureConfig":
        if not (isinstance(self.views, int) and 1 <= self.views <= 512):
            raise ConfigError(f"CaptureConfig.views: expected an int in [1, 512], got {self.views!r}")
        lo, hi = self.elevation_deg
        if not (-90.0 <= lo <= hi <= 90.0):
            raise ConfigError(f"CaptureConfig.elevation_deg: expected -90 <= low <= high <= 90, got {(lo, hi)}")
        lo, hi = self.azimuth_deg
        if not (-360.0 <= lo <= hi <= 360.0 and hi - lo <= 360.0):
            raise ConfigError(f"CaptureConfig.azimuth_deg: expected a range of at most 360 degrees, got {(lo, hi)}")
        for name in ("tip_radius_m", "camera_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.12 <= value <= 0.6):
                raise ConfigError(f"CaptureConfig.{name}: expected in [0.12, 0.6] m, got {value!r}")
        return self


def capture_directions(config: CaptureConfig, start_azimuth_deg: float = -90.0) -> np.ndarray:
    """Unit outward directions [V, 3] (head frame) of the viewpoints: a Fibonacci spiral over the cap (even
    area coverage), sorted into elevation rings of about sqrt(V) views from the top down, each ring swept in
    the direction opposite to the one before, the first starting nearest `start_azimuth_deg` (default -90:
    the subject's left, where the arm stands and its home pose holds the tool)."""
    config.validate()
    n = config.views
    lo, hi = np.radians(config.elevation_deg)
    a0, a1 = np.radians(config.azimuth_deg)
    width = a1 - a0
    k = np.arange(n) + 0.5
    el = np.arcsin(math.sin(lo) + (math.sin(hi) - math.sin(lo)) * k / n)  # area-uniform in elevation
    if width >= 2 * math.pi - 1e-9:
        az = a0 + (k * math.pi * (3 - math.sqrt(5))) % (2 * math.pi)  # golden angle
    else:
        az = a0 + width * ((k * 0.6180339887) % 1.0)
    rings = max(1, round(math.sqrt(n)))
    ring = np.minimum(((n - 1 - np.arange(n)) * rings) // n, rings - 1)  # 0: the top ring
    offset = np.mod(az - math.radians(start_azimuth_deg), 2 * math.pi)
    order = np.lexsort((np.where(ring % 2 == 0, offset, -offset), ring))
    el, az = el[order], az[order]
    # Azimuth 0 is the face (+y), growing toward +x (the subject's right).
    return np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], axis=1)


def sphere_poses(config: CaptureConfig | None = None) -> np.ndarray:
    """Camera poses [V, 4, 4] (T_head_cam) on the cap, each looking at `centre_m`, image up toward +z."""
    config = (config or CaptureConfig()).validate()
    centre = np.asarray(config.centre_m)
    return np.stack([look_at(centre + config.camera_radius_m * d, centre) for d in capture_directions(config)])


@dataclass
class CapturePlan:
    """Reached viewpoints and the trajectory through them."""

    T_head_cam: np.ndarray
    """[V, 4, 4] camera poses of the reached views, in capture order."""
    q: np.ndarray
    """[V, 6] rad, the arm configuration at each view."""
    directions: np.ndarray
    """[V, 3] the outward direction each reached view was planned for."""
    skipped: list[str] = field(default_factory=list)
    """One line per viewpoint the IK could not reach (index and reason)."""
    trajectory: object | None = None
    """`hairbot.robot.timing.JointTrajectory` start -> views -> start (None when not timed)."""
    report: object | None = None
    """`hairbot.robot.safety_report.SafetyReport` of the trajectory."""
    view_samples: list[int] = field(default_factory=list)
    """Trajectory sample index at which each view is captured (the arm at rest)."""

    @property
    def passed(self) -> bool:
        """Whether the trajectory passed every safety rule."""
        return self.report is not None and self.report.passed


def plan_capture(
    config: CaptureConfig | None = None,
    robot=None,
    q_start: np.ndarray | None = None,
    dwell_s: float = 0.2,
    speed_m_s: float = 0.1,
    directions: np.ndarray | None = None,
) -> CapturePlan:
    """Reach the viewpoints in order and join them into one checked trajectory.

    The arm moves by a free-space joint move from q_start to the first reachable view, then from view to view
    with the tool tip on the great circle of radius `tip_radius_m` (it never cuts in toward the hair), tracked
    by the IK from the previous view's configuration and timed from rest to rest at `speed_m_s` (tip speed;
    Ruckig); it stops `dwell_s` at every view, and goes back to q_start by a joint move when that is safe, else
    by retracing its arcs. Every piece is checked by every safety rule as it is planned: a viewpoint the IK
    cannot reach, or whose arc breaks a rule (the IK avoids the scene, not the arm's own links), is reported
    in `skipped` and the next one is tried from the same view. Free-space moves are slowed to keep the
    near-head speed cap. robot: a `hairbot.robot.model.RobotModel` (None: the default scene); q_start: [6]
    rad (None: home); directions: [V, 3] unit viewpoint directions in capture order (None:
    `capture_directions(config)`)."""
    from hairbot.robot.ik import StrokeIK
    from hairbot.robot.model import default_robot
    from hairbot.robot.safety import check_trajectory
    from hairbot.robot.timing import TimingConfig, concatenate, move_at_rest, time_path

    config = (config or CaptureConfig()).validate()
    robot = robot or default_robot()
    ik = StrokeIK(robot)
    timing = TimingConfig()
    dt = timing.dt
    q_start = robot.home_q if q_start is None else np.asarray(q_start, dtype=np.float64)
    centre = np.asarray(config.centre_m)
    T_head_world = np.linalg.inv(robot.T_world_head)

    def failure(move: tuple) -> str | None:
        """The first safety rule a timed piece (q, qd, qdd) breaks, as one line; None when it passes."""
        if len(move[0]) < 4:
            return None
        report = check_trajectory(np.arange(len(move[0])) * dt, *move, robot)
        return None if report.passed else report.failures[0].line()

    def free_move(q0: np.ndarray, q1: np.ndarray) -> tuple:
        """Rest-to-rest joint move, slowed uniformly until it keeps the near-head tool speed cap."""
        limits, stretch = timing.free_space_limits(), 1.0
        for _ in range(5):
            move = move_at_rest(q0, q1, limits.slowed(stretch), dt)
            if len(move[0]) < 4:
                return move
            rule = check_trajectory(np.arange(len(move[0])) * dt, *move, robot).get("tool_speed_near_head")
            if rule.passed or rule.value is None:
                return move
            stretch *= rule.value / rule.limit * 1.05
        return move

    poses, qs, dirs, pieces, arcs, skipped = [], [], [], [], [], []
    todo = capture_directions(config) if directions is None else np.asarray(directions, dtype=np.float64)
    for i, d in enumerate(todo):
        if not dirs:
            tips, axes, seed = (centre + config.tip_radius_m * d)[None], d[None], q_start
        else:
            axes = _great_circle(dirs[-1], d, config.tip_radius_m, ik.config.max_step_m)
            tips, seed = centre + config.tip_radius_m * axes, qs[-1]
        tau = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tips, axis=0), axis=1))])
        try:
            q_arc = ik.solve(
                seed, tips, axes, np.concatenate([[0.5], np.diff(tau) / speed_m_s]), np.full(len(tips), i)
            ).q
        except UnreachablePose as exc:
            skipped.append(f"viewpoint {i}: {str(exc).replace(f'tool pose {i} is ', '')}")
            continue
        if dirs:
            label, (*move, _) = "move", time_path(q_arc, tau, speed_m_s, timing.ramp_s, timing.stroke_limits(), dt)
        else:
            label, move = "approach", free_move(q_start, q_arc[-1])
        problem = failure(tuple(move))
        if problem is not None:
            skipped.append(f"viewpoint {i}: the {label} to it fails a safety rule: {' '.join(problem.split())}")
            continue
        pieces.append((label, *move))
        poses.append(T_head_world @ robot.site_pose_world(q_arc[-1], CAMERA_SITE))
        qs.append(q_arc[-1])
        dirs.append(d)
        arcs.append((q_arc, tau))
    plan = CapturePlan(
        T_head_cam=np.asarray(poses).reshape(-1, 4, 4),
        q=np.asarray(qs).reshape(-1, 6),
        directions=np.asarray(dirs).reshape(-1, 3),
        skipped=skipped,
    )
    if not qs:
        return plan
    dwell = max(2, int(round(dwell_s / dt)) + 1)
    parts, samples, count = [], [], 1
    for label, *move in pieces:
        parts.append((label, *move))
        count += len(move[0]) - 1
        rest = np.repeat(move[0][-1][None], dwell, axis=0)
        samples.append(count - 1)
        parts.append(("capture", rest, np.zeros_like(rest), np.zeros_like(rest)))
        count += dwell - 1
    direct = free_move(plan.q[-1], q_start)
    if len(arcs) == 1 or failure(direct) is None:
        parts.append(("retreat", *direct))
    else:  # retrace the arcs (their configurations, reversed: already checked) and the approach
        for q_arc, tau in reversed(arcs[1:]):
            *move, _ = time_path(q_arc[::-1], tau[-1] - tau[::-1], speed_m_s, timing.ramp_s, timing.stroke_limits(), dt)
            parts.append(("return", *move))
        parts.append(("retreat", *free_move(plan.q[0], q_start)))
    plan.trajectory = traj = concatenate(parts, timing.rate_hz)
    plan.report = check_trajectory(traj.t, traj.q, traj.qd, traj.qdd, robot)
    plan.view_samples = samples
    return plan


def spread_subset(directions: np.ndarray, count: int) -> np.ndarray:
    """Indices (sorted) of `count` of the unit directions [V, 3] spread as evenly as possible (farthest-point
    sampling from the first)."""
    directions = np.asarray(directions, dtype=np.float64)
    if count >= len(directions):
        return np.arange(len(directions))
    chosen = [0]
    closest = directions @ directions[0]  # cosine to the nearest chosen direction
    for _ in range(count - 1):
        pick = int(np.argmin(closest))
        chosen.append(pick)
        closest = np.maximum(closest, directions @ directions[pick])
    return np.sort(np.asarray(chosen))


def _great_circle(a: np.ndarray, b: np.ndarray, radius: float, step: float) -> np.ndarray:
    """Unit directions [M, 3] from a to b along their great circle, a tip step of at most `step` at `radius`
    (both ends included)."""
    angle = math.acos(float(np.clip(a @ b, -1.0, 1.0)))
    count = max(1, math.ceil(angle * radius / step))
    if angle < 1e-9:
        return np.repeat(b[None], count + 1, axis=0)
    s = np.linspace(0.0, 1.0, count + 1)
    v = (np.sin((1 - s) * angle)[:, None] * a + np.sin(s * angle)[:, None] * b) / math.sin(angle)
    return v / np.linalg.norm(v, axis=1, keepdims=True)
