"""Inverse kinematics for strokes: tool poses in the head frame -> joint waypoints, with mink.

Approach
--------
1. Targets. A tool pose is a tip position and a tool axis (unit, tip -> flange) in the head frame. With the
   comb coaxial to the flange (`T_flange_tip` = translation along flange z), it fixes the flange position
   (tip + L * axis) and the flange z axis (-axis); the rotation about the tool axis is free (`flange_targets`).
2. Differential IK (mink, QP solved by daqp), one small step at a time, seeded from the current configuration:
   - a position task on the flange site (target rotation reset to the current one every iteration, so the
     error is exactly the position error) and an `AxisAlignTask` (flange z -> -axis), rank 5 together;
   - the free rotation about the tool axis is decided by damping: a `DampingTask` that weights the wrist
     joints (4, 5, 6) more than the others, so the solver spends the free degree of freedom where it moves the
     wrist least. The choice is deterministic and continuous along a stroke (it depends only on the seed and
     the path), so consecutive strokes chain without wrist flips;
   - limits: joint positions (with a margin, mink `ConfigurationLimit`), joint velocities (mink
     `VelocityLimit`, the arm's max speed times `velocity_scale` over the nominal time between sub-targets),
     and collision avoidance (mink `CollisionAvoidanceLimit`) between the arm's links, the tool adapter and
     the camera on one side and the head, its stand and the table on the other.
3. Tracking. `StrokeIK.solve` walks a dense list of sub-targets (`interpolate_poses`: the stroke's key poses
   joined by a C2 spline, sampled so the tip moves at most `max_step_m` and the axis turns at most
   `max_step_rad` between two), a few iterations each. Each sub-target starts from a predictor (the last joint
   step extrapolated), so one or two corrector iterations suffice. Every sub-target's residual is checked.
4. Failure is loud: a target too far for the arm's reach, a tip inside the head, a residual above
   `position_tolerance_m` / `axis_tolerance_rad`, an infeasible QP or an arm geom penetrating the scene raises
   `UnreachablePose(index, residual)` naming the stroke pose index. No silently wrong trajectory.

The comb shaft is not in the collision pairs (its tip touches the scalp by design); the safety layer checks the
shaft and every link against the head's exact signed distance field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from hairbot.assets import ENV_GEOMS, FLANGE_SITE, IK_ROBOT_GEOMS
from hairbot.errors import ConfigError, UnreachablePose
from hairbot.head import HeadModel, default_head
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.model import RobotModel

MAX_REACH_M = uf850.DH_MODIFIED[2, 1] + math.hypot(uf850.DH_MODIFIED[3, 1], uf850.DH_MODIFIED[3, 2])
"""Shoulder (joint2 axis) to wrist centre at full stretch: a2 + |(a3, d4)| = 0.842 m."""


@dataclass(kw_only=True)
class IKConfig:
    """Differential IK settings (units in the names)."""

    position_tolerance_m: float = 1e-3
    """Largest tip position residual accepted at any pose; above it the pose is unreachable."""
    axis_tolerance_rad: float = math.radians(1.0)
    """Largest tool-axis angle residual accepted at any pose."""
    converge_position_m: float = 5e-5
    """Iterate a sub-target until the tip is this close (then move on)..."""
    converge_axis_rad: float = 5e-4
    """...and the axis this close."""
    max_step_m: float = 0.01
    """Interpolate stroke poses so the tip moves at most this far between two IK sub-targets."""
    max_step_rad: float = math.radians(5.0)
    """...and the tool axis turns at most this much."""
    iterations_per_target: int = 8
    """IK iterations per sub-target while tracking."""
    iterations_first_pose: int = 400
    """IK iterations to reach the first pose from the seed (a free-space move)."""
    predict: bool = True
    """Start each sub-target from the previous joint step extrapolated (then correct with IK iterations)."""
    first_pose_dt_s: float = 0.15
    """Nominal time per iteration while reaching the first pose (scales the velocity limit)."""
    velocity_scale: float = 0.5
    """Fraction of the arm's max joint speed the IK may use between sub-targets."""
    joint_limit_margin_rad: float = 0.02
    """Keep this far inside the joint limits."""
    collision_margin_m: float = 0.01
    """Minimum distance between the arm's geoms and the head, its stand and the table."""
    collision_detection_m: float = 0.06
    """Distance below which a geom pair enters the QP as a constraint."""
    wrist_damping: float = 0.05
    """Damping on joints 4-6 (the arm joints get a tenth): picks the rotation about the tool axis."""
    damping: float = 1e-8
    """Levenberg-Marquardt damping of the QP."""
    axis_cost: float = 0.3
    """Weight of the axis task relative to the position task (1 per metre): 1 mm ~ 0.2 deg."""
    max_tip_penetration_m: float = 0.0
    """A target tip centre deeper than this inside the head surface is unreachable (0: on or outside)."""
    solver: Literal["daqp", "quadprog", "osqp", "proxqp"] = "daqp"
    """QP solver (qpsolvers name); daqp ships with hairbot."""

    def validate(self) -> None:
        positive = (
            "position_tolerance_m",
            "axis_tolerance_rad",
            "converge_position_m",
            "converge_axis_rad",
            "max_step_m",
            "max_step_rad",
            "first_pose_dt_s",
            "velocity_scale",
            "collision_detection_m",
            "wrist_damping",
            "axis_cost",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"IKConfig.{name}: expected a finite number > 0, got {value!r}")
        for name in ("iterations_per_target", "iterations_first_pose"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ConfigError(f"IKConfig.{name}: expected an int >= 1, got {value!r}")
        if self.velocity_scale > 1.0:
            raise ConfigError(f"IKConfig.velocity_scale: expected <= 1, got {self.velocity_scale}")
        if self.converge_position_m > self.position_tolerance_m:
            raise ConfigError(
                "IKConfig.converge_position_m must not exceed position_tolerance_m "
                f"({self.converge_position_m} > {self.position_tolerance_m})"
            )
        if not (0.0 <= self.joint_limit_margin_rad < 0.2):
            raise ConfigError(
                f"IKConfig.joint_limit_margin_rad: expected in [0, 0.2), got {self.joint_limit_margin_rad}"
            )
        if not (0.0 <= self.collision_margin_m < self.collision_detection_m):
            raise ConfigError(
                "IKConfig.collision_margin_m: expected in [0, collision_detection_m), got "
                f"{self.collision_margin_m} (detection {self.collision_detection_m})"
            )
        if self.max_tip_penetration_m < 0:
            raise ConfigError(f"IKConfig.max_tip_penetration_m: expected >= 0, got {self.max_tip_penetration_m}")
        if self.solver not in ("daqp", "quadprog", "osqp", "proxqp"):
            raise ConfigError(f"IKConfig.solver: expected one of daqp, quadprog, osqp, proxqp; got {self.solver!r}")


def flange_targets(tips: np.ndarray, axes: np.ndarray, T_flange_tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flange positions and flange z axes for tool poses (any frame; output in the same frame).

    tips [N, 3] m, axes [N, 3] unit (tip -> flange) -> (flange positions [N, 3], flange z axes [N, 3]).
    Requires a tool coaxial with the flange (T_flange_tip = rotation about z, translation along z), which makes
    the rotation about the tool axis free.
    """
    R, p = T_flange_tip[:3, :3], T_flange_tip[:3, 3]
    if not (np.allclose(R[:, 2], [0, 0, 1], atol=1e-9) and np.allclose(p[:2], 0, atol=1e-9) and p[2] > 0):
        raise ConfigError(
            "flange_targets: expected a tool coaxial with the flange (tip on flange +z), got "
            f"T_flange_tip = {np.round(T_flange_tip, 4).tolist()}"
        )
    axes = np.asarray(axes, dtype=np.float64)
    axes = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    return np.asarray(tips, dtype=np.float64) + p[2] * axes, -axes


def interpolate_poses(
    tips: np.ndarray,
    axes: np.ndarray,
    max_step_m: float,
    max_step_rad: float,
    times: np.ndarray | None = None,
    smooth: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Insert sub-targets between consecutive tool poses so that neither the tip step nor the axis step exceeds
    its maximum; the input poses themselves are kept exactly.

    smooth=False: linear tips, great-circle axes (a polyline, for straight moves). smooth=True (>= 3 poses): a C2
    cubic spline through the poses over `times` (the tips, and the axes renormalised), so a stroke has no
    corners at its key poses and the joint trajectory needs no jerk spikes there.
    -> (tips [M, 3], axes [M, 3], key [M] int: the input pose each sub-target leads to, tau [M]: the time of each
    sub-target on `times` (linear between key poses; index-based when times is None))."""
    tips = np.asarray(tips, dtype=np.float64)
    axes = np.asarray(axes, dtype=np.float64)
    times = np.arange(len(tips), dtype=np.float64) if times is None else np.asarray(times, dtype=np.float64)
    counts = [1]
    for i in range(1, len(tips)):
        angle = math.acos(float(np.clip(axes[i - 1] @ axes[i], -1.0, 1.0)))
        dist = float(np.linalg.norm(tips[i] - tips[i - 1]))
        counts.append(max(1, math.ceil(max(dist / max_step_m, angle / max_step_rad) - 1e-9)))
    key = np.concatenate(
        [np.zeros(1, dtype=np.int64)] + [np.full(n, i, dtype=np.int64) for i, n in enumerate(counts) if i > 0]
    )
    frac = np.concatenate([[1.0]] + [np.arange(1, n + 1) / n for i, n in enumerate(counts) if i > 0])
    prev = times[np.maximum(key - 1, 0)]
    tau = np.where(key == 0, times[0], prev + frac * (times[key] - prev))
    if smooth and len(tips) >= 3 and (np.diff(times) > 0).all():
        from scipy.interpolate import CubicSpline

        out_t = CubicSpline(times, tips)(tau)
        out_a = CubicSpline(times, axes)(tau)
        out_a /= np.linalg.norm(out_a, axis=1, keepdims=True)
        ends = frac == 1.0
        out_t[ends], out_a[ends] = tips[key[ends]], axes[key[ends]]
        return out_t, out_a, key, tau
    out_t, out_a = [tips[:1]], [axes[:1]]
    for i in range(1, len(tips)):
        n = counts[i]
        u = np.arange(1, n + 1) / n
        angle = math.acos(float(np.clip(axes[i - 1] @ axes[i], -1.0, 1.0)))
        out_t.append(tips[i - 1] + u[:, None] * (tips[i] - tips[i - 1]))
        out_a.append(_slerp(axes[i - 1], axes[i], angle, u))
    return np.concatenate(out_t), np.concatenate(out_a), key, tau


def _slerp(a0: np.ndarray, a1: np.ndarray, angle: float, s: np.ndarray) -> np.ndarray:
    if angle < 1e-9:
        return np.repeat(a1[None], len(s), axis=0)
    w0 = np.sin((1 - s) * angle) / math.sin(angle)
    w1 = np.sin(s * angle) / math.sin(angle)
    v = w0[:, None] * a0 + w1[:, None] * a1
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _unreachable(index: int, residual: float, sub_target: int, detail: str) -> UnreachablePose:
    exc = UnreachablePose(index, residual, detail)
    exc.sub_target = sub_target  # which sub-target of the tracked list failed (plan.py names the phase)
    return exc


@dataclass
class IKResult:
    """Joint waypoints for a list of sub-targets, with their residuals."""

    q: np.ndarray  # [M, 6] rad
    position_error_m: np.ndarray  # [M] tip position residual
    axis_error_rad: np.ndarray  # [M] tool axis angle residual
    iterations: int = 0  # all IK iterations
    first_pose_iterations: int = 0  # of which reaching the first target from the seed


class StrokeIK:
    """Differential IK of the tool on the combing scene (one instance per `RobotModel`; not thread-safe)."""

    def __init__(self, robot: RobotModel, config: IKConfig | None = None, head: HeadModel | None = None):
        import mink

        self.config = config or IKConfig()
        self.config.validate()
        self.robot = robot
        self.head = head or default_head()
        self._mink = mink
        m = robot.model
        self.configuration = mink.Configuration(m)
        self.position_task = mink.FrameTask(FLANGE_SITE, "site", position_cost=1.0, orientation_cost=0.0)
        self.axis_task = mink.AxisAlignTask(FLANGE_SITE, "site", axis=(0.0, 0.0, 1.0), cost=self.config.axis_cost)
        w = self.config.wrist_damping
        self.damping_task = mink.DampingTask(m, cost=np.array([0.1 * w, 0.1 * w, 0.1 * w, w, w, w]))
        self.tasks = [self.position_task, self.axis_task, self.damping_task]
        self.configuration_limit = mink.ConfigurationLimit(
            m, gain=0.9, min_distance_from_limits=self.config.joint_limit_margin_rad
        )
        self._vmax = uf850.MAX_JOINT_VELOCITY * self.config.velocity_scale
        self.velocity_limit = mink.VelocityLimit(m, {n: float(v) for n, v in zip(uf850.JOINT_NAMES, self._vmax)})
        self.robot_geoms = robot.geom_ids(IK_ROBOT_GEOMS)
        self.env_geoms = robot.geom_ids(ENV_GEOMS)
        self.collision_limit = mink.CollisionAvoidanceLimit(
            m,
            geom_pairs=[(self.robot_geoms, self.env_geoms)],
            minimum_distance_from_collisions=self.config.collision_margin_m,
            collision_detection_distance=self.config.collision_detection_m,
        )
        self.limits = [self.configuration_limit, self.velocity_limit, self.collision_limit]
        self._T_world_head = robot.T_world_head
        self._shoulder_world = (robot.T_world_base @ np.array([0.0, 0.0, uf850.DH_MODIFIED[0, 2], 1.0]))[:3]
        self._site = robot.flange_site
        self._SE3 = mink.SE3

    # -- helpers -------------------------------------------------------------------------------------------
    def _set_q(self, q: np.ndarray) -> None:
        qpos = self.configuration.data.qpos.copy()
        qpos[self.robot.qpos_adr] = q
        self.configuration.update(qpos)

    def _q(self) -> np.ndarray:
        return self.configuration.data.qpos[self.robot.qpos_adr].copy()

    def _errors(self, p_target: np.ndarray, z_target: np.ndarray) -> tuple[float, float]:
        d = self.configuration.data
        p = d.site_xpos[self._site]
        z = d.site_xmat[self._site].reshape(3, 3)[:, 2]
        return float(np.linalg.norm(p - p_target)), math.acos(float(np.clip(z @ z_target, -1.0, 1.0)))

    def _step(self, p_target: np.ndarray, z_target: np.ndarray, dt: float) -> None:
        d = self.configuration.data
        R = d.site_xmat[self._site].reshape(3, 3)
        self.position_task.set_target(self._SE3.from_rotation_and_translation(self._mink.SO3.from_matrix(R), p_target))
        self.axis_task.set_target(z_target)
        v = self._mink.solve_ik(
            self.configuration, self.tasks, dt, self.config.solver, damping=self.config.damping, limits=self.limits
        )
        self.configuration.integrate_inplace(v, dt)

    def min_env_distance(self) -> tuple[float, str]:
        """Smallest distance between the IK's robot geoms and the scene geoms at the current configuration."""
        m, d = self.robot.model, self.configuration.data
        best, name = math.inf, ""
        fromto = np.empty(6)
        for g1 in self.robot_geoms:
            for g2 in self.env_geoms:
                dist = mujoco.mj_geomDistance(m, d, g1, g2, 0.05, fromto)
                if dist < best:
                    best, name = dist, f"{m.geom(g1).name} - {m.geom(g2).name}"
        return best, name

    # -- public --------------------------------------------------------------------------------------------
    def check_targets(self, tips_head: np.ndarray, axes_head: np.ndarray, key: np.ndarray | None = None) -> None:
        """Reject targets no configuration can reach before iterating: beyond the arm's reach, or the tip inside
        the head. Raises UnreachablePose(index, residual) with the residual in metres."""
        key = np.arange(len(tips_head)) if key is None else key
        p_flange_head, _ = flange_targets(tips_head, axes_head, self.robot.T_flange_tip)
        # Wrist centre = flange + d6 * (tool axis): it must be within reach of the shoulder.
        wrist_head = p_flange_head + uf850.DH_MODIFIED[5, 2] * np.asarray(axes_head)
        wrist_world = wrist_head @ self._T_world_head[:3, :3].T + self._T_world_head[:3, 3]
        excess = np.linalg.norm(wrist_world - self._shoulder_world, axis=1) - MAX_REACH_M
        if (excess > 0).any():
            i = int(np.argmax(excess > 0))  # the first one along the stroke
            raise UnreachablePose(
                int(key[i]), float(excess[i]), f"the wrist would be {excess[i] * 1000:.0f} mm beyond the arm's reach"
            )
        depth = -self.head.sdf(tips_head)
        deep = depth > self.config.max_tip_penetration_m
        if deep.any():
            i = int(np.argmax(deep))
            raise UnreachablePose(
                int(key[i]), float(depth[i]), f"the tool tip is {depth[i] * 1000:.1f} mm inside the head"
            )

    def solve(
        self,
        q_seed: np.ndarray,
        tips_head: np.ndarray,
        axes_head: np.ndarray,
        dt_s: np.ndarray,
        key: np.ndarray | None = None,
        first_pose_iterations: int | None = None,
    ) -> IKResult:
        """Track tool poses (head frame) from q_seed. tips_head/axes_head [M, 3]; dt_s [M] nominal time to reach
        each sub-target from the previous one (the first: from the seed); key [M] the stroke pose index each
        sub-target belongs to (for error reports). -> IKResult with q [M, 6].

        The first target gets `iterations_first_pose` iterations (reaching it from the seed), the others
        `iterations_per_target`. Raises UnreachablePose on any failure (see the module docstring)."""
        cfg = self.config
        tips_head = np.asarray(tips_head, dtype=np.float64)
        axes_head = np.asarray(axes_head, dtype=np.float64)
        key = np.arange(len(tips_head)) if key is None else np.asarray(key)
        self.check_targets(tips_head, axes_head, key)
        p_head, z_head = flange_targets(tips_head, axes_head, self.robot.T_flange_tip)
        R, t = self._T_world_head[:3, :3], self._T_world_head[:3, 3]
        p_world = p_head @ R.T + t
        z_world = z_head @ R.T
        q_seed = np.asarray(q_seed, dtype=np.float64)
        margin = cfg.joint_limit_margin_rad
        if (q_seed < uf850.JOINT_LOWER).any() or (q_seed > uf850.JOINT_UPPER).any():
            raise UnreachablePose(
                int(key[0]),
                math.inf,
                f"the seed configuration {np.round(q_seed, 4).tolist()} is outside the joint limits",
            )
        self._set_q(np.clip(q_seed, uf850.JOINT_LOWER + margin, uf850.JOINT_UPPER - margin))
        n = len(tips_head)
        q_out = np.empty((n, uf850.NUM_JOINTS))
        e_pos = np.empty(n)
        e_axis = np.empty(n)
        total = 0
        lo, hi = uf850.JOINT_LOWER + margin, uf850.JOINT_UPPER - margin
        for i in range(n):
            iters = (first_pose_iterations or cfg.iterations_first_pose) if i == 0 else cfg.iterations_per_target
            dt = cfg.first_pose_dt_s if i == 0 else max(float(dt_s[i]), 1e-3)
            if i >= 2 and cfg.predict:
                # Predictor: continue the last joint step (scaled to this sub-target's nominal time); the
                # corrector iterations below then start second-order close to the solution.
                ratio = dt / max(float(dt_s[i - 1]), 1e-3)
                self._set_q(np.clip(q_out[i - 1] + ratio * (q_out[i - 1] - q_out[i - 2]), lo, hi))
            ep, ea = self._errors(p_world[i], z_world[i])
            for _ in range(iters):
                if ep < cfg.converge_position_m and ea < cfg.converge_axis_rad:
                    break
                try:
                    self._step(p_world[i], z_world[i], dt)
                except self._mink.NoSolutionFound:
                    raise _unreachable(
                        int(key[i]),
                        ep,
                        i,
                        "the IK problem became infeasible (joint limits and collision constraints cannot all hold)",
                    ) from None
                total += 1
                ep, ea = self._errors(p_world[i], z_world[i])
            if i == 0:
                first = total
            if ep > cfg.position_tolerance_m or ea > cfg.axis_tolerance_rad:
                raise _unreachable(int(key[i]), ep, i, self._diagnose(ep, ea, i))
            q_out[i] = self._q()
            e_pos[i], e_axis[i] = ep, ea
        dist, pair = self.min_env_distance()
        if dist < 0:
            raise _unreachable(int(key[-1]), -dist, n - 1, f"{pair} penetrate by {-dist * 1000:.1f} mm")
        return IKResult(
            q=q_out, position_error_m=e_pos, axis_error_rad=e_axis, iterations=total, first_pose_iterations=first
        )

    def _diagnose(self, ep: float, ea: float, i: int) -> str:
        q = self._q()
        margin = self.config.joint_limit_margin_rad + 1e-3
        at_limit = [
            uf850.JOINT_NAMES[j]
            for j in range(6)
            if q[j] < uf850.JOINT_LOWER[j] + margin or q[j] > uf850.JOINT_UPPER[j] - margin
        ]
        dist, pair = self.min_env_distance()
        why = []
        if at_limit:
            why.append(f"{', '.join(at_limit)} at the joint limit")
        if dist < self.config.collision_margin_m + 2e-3:
            why.append(f"collision constraint active ({pair}, {dist * 1000:.1f} mm)")
        reason = "; ".join(why) if why else "did not converge"
        return (
            f"tip off by {ep * 1000:.2f} mm, axis by {math.degrees(ea):.2f} deg at sub-target {i} "
            f"(tolerance {self.config.position_tolerance_m * 1000:.1f} mm / "
            f"{math.degrees(self.config.axis_tolerance_rad):.1f} deg): {reason}"
        )
