"""Time parameterisation with Ruckig: joint waypoints -> a jerk-limited joint trajectory at a fixed control rate.

What the installed community Ruckig (0.19) supports: it computes trajectories with intermediate waypoints
only through its cloud API (it prints "calculate trajectory via cloud API" and fails offline), but it does
accept arbitrary target states (position, velocity, acceleration) and a `minimum_duration`. So waypoints are
chained with consecutive offline Ruckig calls between *intermediate states* (`ruckig_through_states`).

Cartesian moves (`time_path`): the IK waypoints q_i at path parameter tau_i define a cubic spline Q(tau) (C2, so
the stroke's key poses are not corners). A 1-DoF Ruckig profile tau(t) runs the path from rest to rest (cruise
at the nominal speed, jerk-limited ramps); q(t) = Q(tau(t)) then has known velocity, acceleration and jerk by
the chain rule. If any exceeds `headroom` (80 %) of a joint limit, or a caller's ratio (the planner's
near-head tool speed cap) exceeds 1, the profile is stretched uniformly in time until it fits. The states of
q(t) every `stride` control cycles are joined by consecutive Ruckig calls (Time synchronisation, durations on
the control grid), which makes the output jerk-limited by construction and lets Ruckig, not the spline, decide
every sample; because the states come from a feasible trajectory, each segment keeps its nominal duration and
the result follows the spline to a few micrometres (`path_tracking` in the plan's checks measures it).

Free-space moves (`move_at_rest`) are one Ruckig call with phase synchronisation: a straight line in joint
space, time-optimal under the limits.

Every sample is verified against the limits (position, velocity, acceleration, and jerk as the difference of
accelerations over one cycle, exact for Ruckig's piecewise-constant jerk) before a plan returns; start and end
are at rest (`verify_limits`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from hairbot.errors import ConfigError, HairbotError
from hairbot.robot import uf850_constants as uf850


class TimingError(HairbotError):
    """Ruckig could not time a segment, or a sampled trajectory breaks a limit."""


@dataclass(kw_only=True)
class TimingConfig:
    """Control rate and the kinematic limits used for timing."""

    rate_hz: float = 100.0
    """Control rate of the output samples (the xArm servo stream accepts up to 250 Hz)."""
    limit_scale: float = 0.5
    """Fraction of the arm's max joint velocity and acceleration (uf850_constants) used along strokes."""
    jerk_scale: float = 1.0
    """Fraction of the joint jerk limit used (the limit is already the controller's own default, not a maximum)."""
    free_space_scale: float = 0.25
    """Fraction of velocity and acceleration for free-space joint moves (to the approach pose): slower, since
    that path is a straight line in joint space, not in Cartesian space."""
    ramp_s: float = 0.3
    """Cartesian moves reach their nominal speed from rest in about this time (and stop in it)."""

    def validate(self) -> None:
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 1000.0):
            raise ConfigError(f"TimingConfig.rate_hz: expected in [1, 1000] Hz, got {self.rate_hz}")
        for name in ("limit_scale", "jerk_scale", "free_space_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ConfigError(f"TimingConfig.{name}: expected in (0, 1], got {value}")
        if not (math.isfinite(self.ramp_s) and 0.02 <= self.ramp_s <= 5.0):
            raise ConfigError(f"TimingConfig.ramp_s: expected in [0.02, 5] s, got {self.ramp_s}")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    def stroke_limits(self) -> "JointLimits":
        return JointLimits.uf850(self.limit_scale, self.jerk_scale)

    def free_space_limits(self) -> "JointLimits":
        return JointLimits.uf850(self.free_space_scale, self.jerk_scale)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, rad and seconds; each [6]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    @classmethod
    def uf850(cls, scale: float = 1.0, jerk_scale: float | None = None) -> "JointLimits":
        """The arm's limits with velocity and acceleration scaled by `scale`, jerk by `jerk_scale` (default:
        `scale`)."""
        jerk_scale = scale if jerk_scale is None else jerk_scale
        return cls(
            lower=uf850.JOINT_LOWER.copy(),
            upper=uf850.JOINT_UPPER.copy(),
            velocity=uf850.MAX_JOINT_VELOCITY * scale,
            acceleration=uf850.MAX_JOINT_ACCELERATION * scale,
            jerk=uf850.MAX_JOINT_JERK * jerk_scale,
        )

    def slowed(self, factor: float) -> "JointLimits":
        """Limits for the same paths run `factor` times slower (velocity / f, acceleration / f^2, jerk / f^3)."""
        return JointLimits(
            lower=self.lower,
            upper=self.upper,
            velocity=self.velocity / factor,
            acceleration=self.acceleration / factor**2,
            jerk=self.jerk / factor**3,
        )


@dataclass(frozen=True)
class Segment:
    """A labelled sample range [start, stop) of a trajectory (the last segment's stop is len(t))."""

    label: str
    start: int
    stop: int


@dataclass
class JointTrajectory:
    """Joint trajectory sampled at a fixed rate. t [T] s from 0; q, qd, qdd [T, 6] rad, rad/s, rad/s^2."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    rate_hz: float
    segments: list[Segment] = field(default_factory=list)
    joint_names: tuple[str, ...] = uf850.JOINT_NAMES

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    def __len__(self) -> int:
        return len(self.t)

    def freeze(self) -> "JointTrajectory":
        for a in (self.t, self.q, self.qd, self.qdd):
            a.setflags(write=False)
        return self


# ---------------------------------------------------------------------------------------------------------
def _ruckig_input(limits: JointLimits, dt: float) -> tuple:
    import ruckig

    otg = ruckig.Ruckig(uf850.NUM_JOINTS, dt)
    inp = ruckig.InputParameter(uf850.NUM_JOINTS)
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    inp.min_position = limits.lower.tolist()
    inp.max_position = limits.upper.tolist()
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    return otg, inp, ruckig.Trajectory(uf850.NUM_JOINTS), ruckig


def _sample(trajectory, dt: float, include_end: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = int(round(trajectory.duration / dt))
    count = n + 1 if include_end else n
    end = trajectory.duration
    states = np.array([trajectory.at_time(min(k * dt, end)) for k in range(count)], dtype=np.float64)
    return states[:, 0], states[:, 1], states[:, 2]  # [count, 6] each: position, velocity, acceleration


def move_at_rest(q0: np.ndarray, q1: np.ndarray, limits: JointLimits, dt: float) -> tuple[np.ndarray, ...]:
    """Rest-to-rest straight joint-space move (phase synchronised), samples every dt including both ends.
    -> (q, qd, qdd) [n, 6]."""
    otg, inp, traj, ruckig = _ruckig_input(limits, dt)
    inp.synchronization = ruckig.Synchronization.Phase
    inp.current_position = np.asarray(q0, float).tolist()
    inp.target_position = np.asarray(q1, float).tolist()
    for name in ("current_velocity", "current_acceleration", "target_velocity", "target_acceleration"):
        setattr(inp, name, [0.0] * uf850.NUM_JOINTS)
    try:
        result = otg.calculate(inp, traj)
    except ruckig.RuckigError as exc:
        raise TimingError(f"Ruckig rejected the rest-to-rest move: {str(exc).strip().splitlines()[0]}") from None
    if result != ruckig.Result.Working:
        raise TimingError(
            f"Ruckig failed on the rest-to-rest move from {np.round(q0, 4).tolist()} to "
            f"{np.round(q1, 4).tolist()}: {result}"
        )
    return _sample(traj, dt, include_end=True)


def ruckig_through_states(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, steps: np.ndarray, limits: JointLimits, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Consecutive Ruckig calls through intermediate states: segment i goes from state i (q, qd, qdd [N, 6]) to
    state i+1 in at least steps[i] control cycles (Time synchronisation, durations on the control grid; longer
    only where a limit forces it). -> (q, qd, qdd) [T, 6] sampled every dt including the last state, and
    index [N]: the sample at which each state is reached."""
    otg, inp, traj, ruckig = _ruckig_input(limits, dt)
    inp.synchronization = ruckig.Synchronization.Time
    parts_p, parts_v, parts_a = [], [], []
    index = np.zeros(len(q), dtype=np.int64)
    for i in range(len(q) - 1):
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            q[i].tolist(),
            qd[i].tolist(),
            qdd[i].tolist(),
        )
        inp.target_position, inp.target_velocity, inp.target_acceleration = (
            q[i + 1].tolist(),
            qd[i + 1].tolist(),
            qdd[i + 1].tolist(),
        )
        inp.minimum_duration = float(steps[i] * dt)
        try:
            result = otg.calculate(inp, traj)
        except ruckig.RuckigError as exc:  # raised for states that must break a limit
            raise TimingError(
                f"Ruckig rejected the states of segment {i}: {str(exc).strip().splitlines()[0]}"
            ) from None
        if result != ruckig.Result.Working:
            raise TimingError(
                f"Ruckig failed on segment {i} (q {np.round(q[i], 4).tolist()} -> "
                f"{np.round(q[i + 1], 4).tolist()}): {result}"
            )
        p, v, a = _sample(traj, dt, include_end=False)
        parts_p.append(p)
        parts_v.append(v)
        parts_a.append(a)
        index[i + 1] = index[i] + len(p)
    parts_p.append(q[-1:])
    parts_v.append(qd[-1:])
    parts_a.append(qdd[-1:])
    return np.concatenate(parts_p), np.concatenate(parts_v), np.concatenate(parts_a), index


def _path_profile(length: float, speed: float, ramp_s: float, dt: float):
    """1-DoF Ruckig profile of the path parameter from 0 to length at rest at both ends: cruise at `speed`,
    reach it in about ramp_s (peak acceleration 2 speed / ramp, jerk 4 speed / ramp^2). Samples every dt.
    -> (s, s_dot, s_ddot) [n + 1]."""
    import ruckig

    otg = ruckig.Ruckig(1, dt)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [float(length)]
    inp.max_velocity = [speed]
    # The peak acceleration of a jerk-limited ramp to `speed` is sqrt(jerk x speed) = 2 speed / ramp_s exactly:
    # an acceleration limit at that value is the profile's degenerate case, where Ruckig raises for some
    # inputs. A limit 0.1 % above it is never reached and leaves the profile the same.
    inp.max_acceleration = [2.0 * speed / ramp_s * 1.001]
    inp.max_jerk = [4.0 * speed / ramp_s**2]
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    traj = ruckig.Trajectory(1)
    try:
        result = otg.calculate(inp, traj)
    except ruckig.RuckigError:
        result = None
    if result != ruckig.Result.Working:
        raise TimingError(f"Ruckig failed on the path profile (length {length:.4g}, speed {speed:.4g})")
    p, v, a = (x[:, 0] for x in _sample(traj, dt, include_end=True))
    p[-1], v[-1], a[-1] = length, 0.0, 0.0
    return p, v, a


def time_path(
    q: np.ndarray,
    tau: np.ndarray,
    speed: float,
    ramp_s: float,
    limits: JointLimits,
    dt: float,
    headroom: float = 0.8,
    stride: int = 5,
    speed_ratio=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Jerk-limited joint trajectory along a Cartesian path, from rest to rest.

    q [N, 6] rad: IK waypoints at path parameter tau [N] (increasing from 0; metres along the tool axis for a
    descent, the stroke's own clock in seconds for a stroke). The joint path is the cubic spline Q(tau) through
    the waypoints; the path is run with a 1-DoF Ruckig profile tau(t) (cruise `speed` tau-units per second,
    jerk-limited ramps of `ramp_s`). If the resulting joint velocity, acceleration or jerk exceeds `headroom`
    of a limit, the whole profile is stretched in time (speed / r, ramp * r) until it fits; `speed_ratio`, if
    given, maps the sampled joint path [T, 6] to another ratio that must not exceed 1 and that scales like a
    velocity (the planner's near-head tool speed cap). The states of q(t) = Q(tau(t)) every `stride` cycles are
    then joined by consecutive Ruckig calls.
    -> (q, qd, qdd) [T, 6] and info {"speed", "ramp_s", "stretch", "limited_by"} (stretch > 1: slower than
    nominal; limited_by: "joint limits" or "speed cap").
    """
    q = np.asarray(q, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != uf850.NUM_JOINTS or len(q) < 2 or tau.shape != (len(q),):
        raise TimingError(f"time_path: expected q [N>=2, 6] and tau [N], got {q.shape} and {tau.shape}")
    if tau[0] != 0.0 or not (np.diff(tau) > 0).all():
        raise TimingError("time_path: tau must increase strictly from 0")
    Q = CubicSpline(tau, q) if len(q) > 2 else None
    stretch = 1.0
    limited_by = ""
    r_speed0, f0 = None, 1.0
    for _ in range(6):
        s, sd, sdd = _path_profile(tau[-1], speed / stretch, ramp_s * stretch, dt)
        if Q is None:  # two waypoints: a straight joint-space segment
            dq = (q[1] - q[0]) / tau[-1]
            qq = q[0] + s[:, None] * dq
            v = sd[:, None] * dq
            a = sdd[:, None] * dq
        else:
            qq, d1, d2 = Q(s), Q(s, 1), Q(s, 2)
            v = d1 * sd[:, None]
            a = d2 * sd[:, None] ** 2 + d1 * sdd[:, None]
        jerk = np.diff(a, axis=0) / dt
        r_joint = (
            max(
                float(np.max(np.abs(v) / limits.velocity)),
                math.sqrt(float(np.max(np.abs(a) / limits.acceleration))),
                float(np.cbrt(np.max(np.abs(jerk) / limits.jerk))),
            )
            / headroom
        )
        if speed_ratio is None:
            r_speed = 0.0
        elif r_speed0 is None:
            r_speed = r_speed0 = float(speed_ratio(qq))
            f0 = stretch
        else:  # speeds scale exactly as 1 / stretch along the same path
            r_speed = r_speed0 * f0 / stretch
        r = max(r_joint, r_speed)
        if r <= 1.0:
            break
        limited_by = "speed cap" if r_speed > r_joint else "joint limits"
        stretch *= r * 1.02
    else:
        raise TimingError(f"time_path: could not fit the path within the joint limits (last ratio {r:.3g})")
    qq[0], qq[-1] = q[0], q[-1]
    v[0] = v[-1] = a[0] = a[-1] = 0.0
    n = len(s) - 1
    idx = np.unique(np.concatenate([np.arange(0, n, stride), [n]]))
    out_q, out_qd, out_qdd, _ = ruckig_through_states(qq[idx], v[idx], a[idx], np.diff(idx), limits, dt)
    return (
        out_q,
        out_qd,
        out_qdd,
        {"speed": speed / stretch, "ramp_s": ramp_s * stretch, "stretch": stretch, "limited_by": limited_by},
    )


def verify_limits(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: JointLimits, dt: float, rtol: float = 1e-6
) -> None:
    """Raise TimingError unless every sample respects the limits and the trajectory starts and ends at rest.
    Jerk is checked as |qdd[k+1] - qdd[k]| / dt, exact for Ruckig's piecewise-constant jerk."""
    pos_tol = 1e-9
    checks = (
        ("position below the lower limit", limits.lower - q, pos_tol),
        ("position above the upper limit", q - limits.upper, pos_tol),
    )
    for what, excess, tol in checks:
        if (excess > tol).any():
            k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
            raise TimingError(f"sample {k}: {uf850.JOINT_NAMES[j]} {what} by {excess[k, j]:.3g} rad")
    jerk = np.diff(qdd, axis=0) / dt
    for what, value, limit in (
        ("velocity", qd, limits.velocity),
        ("acceleration", qdd, limits.acceleration),
        ("jerk", jerk, limits.jerk),
    ):
        ratio = np.abs(value) / limit
        if (ratio > 1.0 + rtol).any():
            k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            raise TimingError(
                f"sample {k}: {uf850.JOINT_NAMES[j]} {what} {value[k, j]:.4g} exceeds the limit {limit[j]:.4g}"
            )
    for where, k in (("start", 0), ("end", -1)):
        if np.abs(qd[k]).max() > 1e-9 or np.abs(qdd[k]).max() > 1e-9:
            raise TimingError(
                f"the trajectory does not {where} at rest: |qd| {np.abs(qd[k]).max():.3g}, "
                f"|qdd| {np.abs(qdd[k]).max():.3g}"
            )


def concatenate(parts: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], rate_hz: float) -> JointTrajectory:
    """Join rest-to-rest pieces (label, q, qd, qdd), each including both end samples; the shared samples at the
    joints (equal configurations at rest) are kept once. Consecutive pieces with one label form one segment."""
    qs, vs, accs, segments = [], [], [], []
    start = 0
    for n, (label, q, qd, qdd) in enumerate(parts):
        if n > 0:
            if np.abs(q[0] - qs[-1][-1]).max() > 1e-9:
                raise TimingError(f"segment '{label}' does not start where the previous one ends")
            q, qd, qdd = q[1:], qd[1:], qdd[1:]
        qs.append(q)
        vs.append(qd)
        accs.append(qdd)
        stop = start + len(q)
        if segments and segments[-1].label == label:
            segments[-1] = Segment(label=label, start=segments[-1].start, stop=stop)
        else:
            segments.append(Segment(label=label, start=start, stop=stop))
        start = stop
    q = np.concatenate(qs)
    return JointTrajectory(
        t=np.arange(len(q)) / rate_hz,
        q=q,
        qd=np.concatenate(vs),
        qdd=np.concatenate(accs),
        rate_hz=rate_hz,
        segments=segments,
    )
