"""The planner never emits a stroke that fails the robot checks (issue 25, section 5).

Every stroke the planner can emit is one `ActionSpace.check` accepted (the robot layer's `plan_stroke`: IK,
Ruckig timing, every safety rule). Here thousands of actions are drawn the way MPPI draws them (its noise around
means spread over the whole box, through the planner's prefilter), and every accepted stroke's trajectory is
checked again by code that shares nothing with the robot layer but its forward kinematics (DH), its limits' values
and the head mesh:

    ik_reach        the sampled tool tip passes within 2 mm of every commanded stroke pose, the tool axis
                    within 3 degrees of it there (the IK solution reaches the stroke)
    joint_limits    q inside the joint limits (uf850_constants) by the safety margin; finite-difference joint
                    speed and acceleration within the allowed fractions of the arm's limits
    start_rest      the trajectory starts at q_start and is at rest at both ends
    eye_keepout     the tip and the tool's centre line (tip to flange, 5 mm apart, the shaft's radius) stay
                    EYE_RADIUS + 3 cm from both eye centres
    face_keepout    those points stay 2 cm (less half the mesh's longest edge) from every head-mesh vertex
                    labelled FACE or EYE (the safety rule's own words, "within face_margin_m of the face"; the
                    older code measured only points whose nearest surface point is on the face, which let 22
                    of 131 accepted draws over the scalp come within 2.4-18 mm of the forehead and the temples:
                    the robot layer's rule now measures every point to the face,
                    `hairbot.robot.safety.check_face_keepout`, issue 25)
    tip_outside     the tip centre is not inside the head (signed distance >= 0)
    workspace       the tip inside the safety layer's box
    speed           those points move at most 0.15 m/s while within 5 cm of the head (distance to the mesh's
                    vertices less half the longest edge: exact beyond the signed distance grid too), 0.5 m/s
                    anywhere
    duration        the stroke part lasts at most `ActionConfig.max_duration_s`

The fast tests (about 30 s on 2 CPU cores, 60 s with other jobs on them) check 2,048 sampled actions' prefilter,
96 robot checks and 12 whole plans; HAIRBOT_SLOW=1 runs 16,384 sampled actions, 2,000 robot checks and 600
plans (tens of minutes; pyproject registers no `slow` marker, hence the variable).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from hairbot import Planner, PlannerConfig
from hairbot.dynamics import IdentityDynamics
from hairbot.hair.styles import make_hairstyle
from hairbot.head import EYE_CENTERS, EYE_RADIUS, HeadRegion, default_head, head_regions
from hairbot.planning import ActionSpace, CostConfig, MPPIConfig, PlanningError
from hairbot.planning.mppi import MPPI
from hairbot.robot import SafetyConfig, check_trajectory, default_robot, plan_stroke
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.kinematics import tool_tip_and_axis
from hairbot.state import GridConfig, SegmentConfig, voxelize_strands
from hairbot.stroke import TOOL_RADIUS_M

SLOW = os.environ.get("HAIRBOT_SLOW") == "1"
GRID = GridConfig(shape=(32, 32, 64), voxel_m=0.0105, origin_m=(-0.168, -0.184, -0.50))
COST = CostConfig(segments=SegmentConfig(num_seeds=48, step_m=0.0105))


def spread_means(space: ActionSpace, count: int, seed: int) -> torch.Tensor:
    """[count, D] means uniform over the whole box (many of their samples leave the scalp or the arm's reach)."""
    g = torch.Generator().manual_seed(seed)
    return space.lower + (space.upper - space.lower) * torch.rand(count, space.dim, generator=g, dtype=torch.float64)


def mppi_samples(space: ActionSpace, means: torch.Tensor, per_mean: int, seed: int) -> tuple[torch.Tensor, np.ndarray]:
    """First actions [M * per_mean, D] drawn by MPPI (the planner's noise and redraws) around each mean, with
    the planner's prefilter verdict [M * per_mean] (horizon 1: the first action is the one executed)."""
    samples, accepted = [], []
    accept = lambda u: space.prefilter(u.reshape(-1, space.dim)).reshape(u.shape[:2]).all(-1)  # noqa: E731
    for i, mean in enumerate(means):
        config = MPPIConfig(num_samples=per_mean, horizon=1, seed=seed + i)
        mppi = MPPI(config, space.lower, space.upper, space.periodic, initial=mean)
        u, ok = mppi.sample(accept)
        samples.append(u[:, 0])
        accepted.append(np.asarray(ok))
    return torch.cat(samples), np.concatenate(accepted)


class Verifier:
    """The independent checks of a checked stroke trajectory (module docstring); `violations` names the failures."""

    def __init__(self, space: ActionSpace):
        self.space = space
        self.robot = default_robot()
        self.head = default_head()
        self.safety = SafetyConfig()
        face = np.isin(self.head.vertex_regions, (HeadRegion.FACE, HeadRegion.EYE))
        self.face = cKDTree(self.head.vertices[face].astype(np.float64))
        self.mesh = cKDTree(self.head.vertices.astype(np.float64))
        edges, _ = self.mesh.query(self.head.vertices, k=2)
        self.slack = 0.5 * float(edges[:, 1].max()) + 1e-4
        """The distance to a mesh vertex exceeds the distance to the surface by at most half the longest edge."""
        self.flange_m = float(np.linalg.norm(self.robot.T_flange_tip[:3, 3]))

    def tool_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q [T, 6] -> (tip [T, 3], axis [T, 3], centre-line points [T, P, 3]) head frame."""
        T = self.robot.T_head_base
        tip, axis = tool_tip_and_axis(uf850.dh_flange_pose(q), self.robot.T_flange_tip)
        tip = tip @ T[:3, :3].T + T[:3, 3]
        axis = axis @ T[:3, :3].T
        s = np.linspace(0.0, self.flange_m, max(2, math.ceil(self.flange_m / 0.005) + 1))
        return tip, axis, tip[:, None] + s[None, :, None] * axis[:, None]

    def violations(self, checked, q_start: np.ndarray) -> list[str]:
        sc, cfg = self.safety, self.space.config
        out = []
        tr = checked.trajectory
        t, q, qd, qdd = tr.t, tr.q, tr.qd, tr.qdd
        dt = float(np.diff(t).mean())
        stroke = checked.stroke
        rows = checked.segment("stroke")
        tip, axis, line = self.tool_points(q)

        # ik_reach: every commanded pose is reached by a sample of the stroke part.
        gap = np.linalg.norm(tip[rows][:, None] - stroke.tips[None], axis=-1)  # [R, P]
        nearest = gap.argmin(0)
        turn = np.degrees(np.arccos(np.clip((axis[rows][nearest] * stroke.axes).sum(-1), -1.0, 1.0)))
        if gap.min(0).max() > 0.002 or turn.max() > 3.0:
            out.append(f"ik_reach: {gap.min(0).max() * 1e3:.2f} mm, {turn.max():.2f} deg")

        # joint_limits
        lo = uf850.JOINT_LOWER + sc.joint_limit_margin_rad
        hi = uf850.JOINT_UPPER - sc.joint_limit_margin_rad
        if (q < lo).any() or (q > hi).any():
            out.append(f"joint_limits: position {np.minimum(q - lo, hi - q).min():.4f} rad")
        v = np.abs(np.diff(q, axis=0)) / dt
        if (v > uf850.MAX_JOINT_VELOCITY * sc.max_joint_velocity_fraction * (1 + 1e-6)).any():
            out.append(f"joint_limits: velocity {v.max():.3f} rad/s")
        a = np.abs(np.diff(q, n=2, axis=0)) / dt**2
        if (a > uf850.MAX_JOINT_ACCELERATION * sc.max_joint_acceleration_fraction * (1 + 1e-6)).any():
            out.append(f"joint_limits: acceleration {a.max():.3f} rad/s^2")

        # start_rest
        if np.abs(q[0] - q_start).max() > 1e-9:
            out.append(f"start_rest: starts {np.abs(q[0] - q_start).max():.2e} rad from q_start")
        if max(np.abs(qd[[0, -1]]).max(), np.abs(qdd[[0, -1]]).max()) > 1e-9:
            out.append("start_rest: not at rest at an end")

        # eye_keepout and face_keepout: the tip and the tool's centre line.
        points = line.reshape(-1, 3)
        eye = np.linalg.norm(points[:, None] - EYE_CENTERS[None], axis=-1).min(-1) - TOOL_RADIUS_M
        if eye.min() < EYE_RADIUS + sc.eye_margin_m:
            out.append(f"eye_keepout: {eye.min() * 1e3:.1f} mm from an eye centre")
        bound = sc.face_margin_m + TOOL_RADIUS_M + 0.01  # farther points are clear (the query stops there: fast)
        face = self.face.query(points, distance_upper_bound=bound)[0].reshape(line.shape[:2]) - TOOL_RADIUS_M
        if face.min() < sc.face_margin_m - self.slack:
            k, p = np.unravel_index(int(face.argmin()), face.shape)
            out.append(
                f"face_keepout: {face.min() * 1e3:.1f} mm from the face ({_part(tr, k)}, {p * 5} mm up the tool)"
            )

        # tip_outside, workspace
        sdf = self.head.sdf(tip)
        if sdf.min() < -1e-6:
            out.append(f"tip_outside: {sdf.min() * 1e3:.2f} mm inside the head")
        if (tip < np.asarray(sc.workspace_min_head)).any() or (tip > np.asarray(sc.workspace_max_head)).any():
            out.append("workspace: the tip leaves the box")

        # speed of the tip and the centre line, near the head and anywhere.
        speed = np.linalg.norm(np.diff(line, axis=0), axis=-1) / dt  # [T-1, P]
        bound = sc.near_head_distance_m + TOOL_RADIUS_M + self.slack + 0.01
        dist = (
            self.mesh.query(points, distance_upper_bound=bound)[0].reshape(line.shape[:2]) - self.slack - TOOL_RADIUS_M
        )
        near = np.minimum(dist[:-1], dist[1:]) < sc.near_head_distance_m
        near_speed = np.where(near, speed, 0.0)
        if near_speed.max() > sc.max_tool_speed_near_head_m_s:
            k, p = np.unravel_index(int(near_speed.argmax()), near_speed.shape)
            out.append(f"speed: {near_speed.max():.3f} m/s near the head ({_part(tr, k)}, {p * 5} mm up the tool)")
        if speed.max() > sc.max_tool_speed_m_s:
            out.append(f"speed: {speed.max():.3f} m/s")

        # duration
        if t[rows][-1] - t[rows][0] > cfg.max_duration_s + 1e-9:
            out.append(f"duration: {t[rows][-1] - t[rows][0]:.2f} s")
        return out


def _part(trajectory, k: int) -> str:
    """The segment label of sample k."""
    return next((s.label for s in trajectory.segments if s.start <= k < s.stop), "?")


@pytest.fixture(scope="module")
def space() -> ActionSpace:
    return ActionSpace()


@pytest.fixture(scope="module")
def verifier(space) -> Verifier:
    return Verifier(space)


def test_mppi_samples_stay_in_the_box_and_the_prefilter_keeps_the_comb_on_the_scalp(space):
    """Thousands of MPPI draws: in the bounds (heading wrapped), and every accepted comb path over the scalp when
    checked 3x denser than the prefilter does."""
    means = 512 if SLOW else 64
    samples, accepted = mppi_samples(space, spread_means(space, means, seed=0), per_mean=32, seed=0)
    assert len(samples) == 32 * means and accepted.sum() > 8 * means
    assert bool(((samples >= space.lower) & (samples <= space.upper)).all())
    p = samples[torch.as_tensor(accepted)].numpy()
    d0, pivot, angle = space._start(p)
    points, _ = space._arc(d0, pivot, angle, 3 * space._region_points)
    regions = head_regions(points)
    off = ~np.isin(regions, [HeadRegion.SCALP]).all(-1)
    assert off.sum() == 0, f"{off.sum()} of {len(p)} accepted comb paths cross a non-scalp region between checks"


def _checked_strokes(space, verifier, count: int, seed: int) -> tuple[int, int, list[str]]:
    """Robot-check `count` prefilter-accepted MPPI draws, half from home and half chained from the previous
    accepted stroke's end; verify every accepted one. -> (checked, accepted, violations)."""
    samples, accepted = mppi_samples(space, spread_means(space, count, seed), per_mean=4, seed=seed)
    p = samples[torch.as_tensor(accepted)][:count]
    found, passed = [], 0
    q = None
    for i, action in enumerate(p):
        q_start = None if i % 2 == 0 else q
        checked = space.check(action, q_start)
        if checked is None:
            continue
        passed += 1
        start = verifier.robot.home_q if q_start is None else q_start
        found += [f"action {action.numpy().round(3).tolist()}: {v}" for v in verifier.violations(checked, start)]
        q = checked.q[-1]
    return len(p), passed, found


def test_every_stroke_the_robot_check_accepts_passes_the_independent_checks(space, verifier):
    count = 2000 if SLOW else 96
    checked, passed, found = _checked_strokes(space, verifier, count, seed=1)
    assert checked == count and passed > count // 4  # the test saw many feasible and many infeasible strokes
    assert not found, f"{len(found)} violations in {passed} accepted strokes:\n" + "\n".join(found[:20])


def test_every_plan_the_planner_returns_passes_the_robot_checks_again(space, verifier):
    """Whole plans (identity model: every sample costs the same, so the lazy robot check visits many): from means
    spread over the box, from home and chained from the previous plan's end, with proposals and with every
    horizon step checked. Each result's stroke is the checked one, planned from the planner's q_start, and passes
    the independent checks and a fresh `plan_stroke` + `check_trajectory`."""
    hair = make_hairstyle("short_crop", num_strands=30, num_vertices=8, seed=0)
    goal = voxelize_strands(hair.positions, GRID)
    moved = hair.positions.copy()
    moved[:, 2:] += np.array([0.0, 0.01, 0.0], np.float32)
    current = voxelize_strands(moved, GRID)
    plans = 600 if SLOW else 12
    means = spread_means(space, plans, seed=2)
    rng = np.random.default_rng(3)
    planned, found = 0, []
    q = None
    for i in range(plans):
        config = PlannerConfig(
            mppi=MPPIConfig(num_samples=4, horizon=2, iterations=2, seed=i, weight_tolerance=0.0),
            cost=COST,
            initial=tuple(means[i].tolist()),
            check_steps="all" if i % 3 == 2 else "first",
        )
        planner = Planner(IdentityDynamics(grid=GRID), goal, config, q_start=q if i % 2 else None)
        proposals = spread_means(space, 2, seed=100 + i).numpy() if i % 4 == 1 else None
        q_start = verifier.robot.home_q if planner.q_start is None else planner.q_start.copy()
        try:
            result = planner.plan(current, proposals=proposals)
        except PlanningError:  # no sample passed: nothing emitted
            continue
        planned += 1
        tr = result.trajectory
        np.testing.assert_array_equal(tr.stroke.tips, result.stroke.tips)
        np.testing.assert_array_equal(result.stroke.tips, space.decode(result.params[None])[0].tips)
        np.testing.assert_array_equal(tr.q_start, q_start)
        params = torch.as_tensor(result.params)
        assert bool(((params >= space.lower) & (params <= space.upper)).all())
        assert bool(space.prefilter(result.params[None])[0])
        found += [f"plan {i}: {v}" for v in verifier.violations(tr, q_start)]
        assert plan_stroke(result.stroke, q_start).passed  # planned afresh: raises on any violation
        assert check_trajectory(
            tr.t, tr.q, tr.trajectory.qd, tr.trajectory.qdd, verifier.robot
        ).passed  # the returned samples, again
        if config.check_steps == "all":
            q_end = tr.q[-1]
            for step in result.sequence[1:]:
                nxt = plan_stroke(space.decode(step[None])[0], q_end)
                found += [f"plan {i} later step: {v}" for v in verifier.violations(nxt, q_end)]
                q_end = nxt.q[-1]
        q = tr.q[-1] if rng.random() < 0.8 else None
    assert planned >= plans // 2
    assert not found, f"{len(found)} violations in {planned} plans:\n" + "\n".join(found[:20])
