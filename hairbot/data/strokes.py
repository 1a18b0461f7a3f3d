"""Random combing strokes for the synthetic dataset, each checked by the robot stack.

Paper, Experiments > "Data": per hairstyle, random tool motions that either mess or clean the hair. A stroke
here is one pass of the comb along the scalp (`hairbot.stroke.scalp_stroke`: approach along the outward normal,
comb along a great-circle arc with the tip a set height above the scalp, lift off), sampled as:

1. start: a point of the scalp (`HeadRegion.SCALP`, area-uniform; never face, eyes or ears);
2. heading (tangent to the scalp at the start), by kind:
   - "clean": along the hairstyle's flow (root -> tip of the neat rest strands near the start, see `HairFlow`),
   - messing, one of `mess_directions` uniformly: "against" the flow, "across" it (either side), or "random";
   every heading but "random" is jittered by up to `heading_jitter_deg`;
3. length along the scalp, tip height above the scalp (`depth_m`: 5 mm is a 1 mm gap under the 4 mm tip
   radius, the deepest the comb goes into the hair), tip speed;
4. tool axis: the outward normal leaned by `tilt_deg` toward the head's up direction (+z projected on the
   tangent plane), turned about the normal by up to `tilt_azimuth_deg` (the arm stands low at the head's -x
   side; leaning up keeps the flange within its reach);
5. checks, in order, each rejection counted under its reason:
   - "region:<NAME>": the path leaves `allowed_regions` (face, ears, neck, ...) within the shortest allowed
     length; a longer path is cut where it leaves them (cleaning strokes stop at the hairline);
   - the robot stack (`hairbot.robot.plan_stroke`: IK, Ruckig timing, every safety rule incl. eye/face
     keep-out zones and the 0.15 m/s near-head speed cap): "unreachable", "timing" or "safety:<rule>";
   - "too_slow": the tool track (below) lasts longer than `max_duration_s`.
   Candidates are drawn until one passes (at most `max_attempts`).

The hair is then driven by one of two tool paths (`ToolPath`), both behind the same check:
"arm" (default): the tool poses of the checked joint trajectory's stroke segment (forward kinematics of what
the arm executes: Ruckig ramps, a stop at the put-down and at the lift-off corner, any slow-down to respect
the joint limits or the speed cap, the <= 2 mm tracking error);
"stroke" (`--kinematic-only`): the sampled stroke's poses at its own constant-speed timing.
Both are resampled at the simulator's step, linearly between their poses (`hairbot.stroke.ToolTrack`):
`SampledStroke.tool_tips[k]` is the pose at time k * dt.

Everything is a function of the `numpy.random.Generator` passed to `StrokeSampler.sample`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.spatial import cKDTree

from hairbot.errors import ConfigError, HairbotError, SafetyViolation, UnreachablePose, require, require_range
from hairbot.head import CRANIUM_CENTER, HeadModel, HeadRegion, default_head, head_regions
from hairbot.stroke import Stroke, ToolTrack, scalp_path, scalp_stroke

if TYPE_CHECKING:
    from hairbot.robot import CheckedTrajectory, PlanConfig

MotionKind = Literal["clean", "against", "across", "random"]
"""What a stroke does to the hair: "clean" combs along the flow; the others mess it."""
MessDirection = Literal["against", "across", "random"]
ToolPath = Literal["arm", "stroke"]
"""Which tool motion drives the hair: the checked arm trajectory's, or the sampled stroke's (kinematic only)."""

_UP = np.array([0.0, 0.0, 1.0])
REGION_CHECK_STEP_M = 0.002
"""Spacing of the points at which a candidate path's head region is checked, m."""


class StrokeSamplingError(HairbotError):
    """No sampled candidate passed the checks within the allowed attempts."""


class StrokeRejected(HairbotError):
    """One candidate stroke failed a check; `reason` is the counted name ("unreachable", "safety:<rule>", ...)."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


@dataclass(kw_only=True)
class StrokeSamplerConfig:
    """Distributions of the sampled strokes (ranges are uniform, (low, high))."""

    clean_fraction: float = 0.4
    """Probability that a stroke cleans (combs along the flow); otherwise it messes."""
    mess_directions: tuple[MessDirection, ...] = ("against", "across", "random")
    """Headings of messing strokes, drawn uniformly."""
    heading_jitter_deg: float = 15.0
    """Uniform jitter of a flow-relative heading, +- degrees."""
    length_m: tuple[float, float] = (0.04, 0.12)
    """Length of the comb path along the scalp (approach and lift-off excluded), m."""
    depth_m: tuple[float, float] = (0.005, 0.015)
    """Tip centre height above the scalp while combing, m (smaller = deeper into the hair)."""
    speed_m_s: tuple[float, float] = (0.04, 0.12)
    """Commanded tip speed, m/s (the safety cap near the head is 0.15 m/s)."""
    approach_m: float = 0.03
    """The tip comes down onto the path, and lifts off it, along the normal over this distance, m."""
    poses: int = 16
    """Comb poses along the scalp path (`scalp_stroke`'s poses)."""
    tilt_deg: tuple[float, float] = (20.0, 50.0)
    """Lean of the tool axis from the outward normal toward the head's up direction, degrees."""
    tilt_azimuth_deg: float = 30.0
    """The lean's direction turns about the normal by up to +- this, degrees."""
    flow_radius_m: float = 0.02
    """Rest-strand segments within this distance of the start point give the local flow, m."""
    allowed_regions: tuple[str, ...] = ("SCALP",)
    """`HeadRegion` names the comb path may pass over."""
    max_duration_s: float = 12.0
    """Longest tool track accepted, s ("too_slow" otherwise): the arm slows some strokes down (the joint jerk
    limit where the comb turns fast with the scalp's normal, the near-head speed cap), and one long stroke
    holds up its whole unit."""
    max_attempts: int = 200
    """Candidates drawn per accepted stroke before giving up."""

    def validate(self) -> "StrokeSamplerConfig":
        need = functools.partial(require, self)
        need(0.0 <= self.clean_fraction <= 1.0, "clean_fraction", "in [0, 1]")
        need(
            len(self.mess_directions) > 0 and set(self.mess_directions) <= {"against", "across", "random"},
            "mess_directions",
            "a non-empty tuple of 'against', 'across', 'random'",
        )
        need(0.0 <= self.heading_jitter_deg <= 180.0, "heading_jitter_deg", "in [0, 180]")
        for name, lo, hi in (
            ("length_m", 0.005, 0.3),
            ("depth_m", 0.0, 0.05),
            ("speed_m_s", 1e-3, 0.15),
            ("tilt_deg", 0.0, 80.0),
        ):
            require_range(self, name, lo, hi)
        need(0.0 <= self.tilt_azimuth_deg <= 180.0, "tilt_azimuth_deg", "in [0, 180]")
        need(0.0 < self.approach_m <= 0.2, "approach_m", "in (0, 0.2] m")
        need(self.poses >= 2, "poses", ">= 2")
        need(self.flow_radius_m > 0, "flow_radius_m", "> 0 m")
        need(
            len(self.allowed_regions) > 0 and all(r in HeadRegion.__members__ for r in self.allowed_regions),
            "allowed_regions",
            f"names of {list(HeadRegion.__members__)}",
        )
        need(self.max_duration_s > 0, "max_duration_s", "> 0 s")
        need(self.max_attempts >= 1, "max_attempts", ">= 1")
        return self


@dataclass(frozen=True)
class SampledStroke:
    """An accepted stroke and the tool track that drives the simulator."""

    kind: MotionKind
    stroke: Stroke
    """The sampled stroke (head frame), as checked by the robot stack."""
    tool_tips: np.ndarray
    """[L, 3] m, head frame: tool tip at time k * dt (k = 0 .. L-1), from the `ToolPath` source."""
    tool_axes: np.ndarray
    """[L, 3] unit, tip -> flange, at the same times."""
    params: dict
    """The sampled parameters and derived figures (JSON-ready): kind, start point, heading, length, depth,
    speed, tilt, flow source, track duration, attempts."""
    rejections: tuple[str, ...] = field(default=())
    """Reasons of the candidates rejected before this one, in order."""


class HairFlow:
    """The flow of a neat hairstyle along the scalp: mean root -> tip direction of the rest strand segments
    near a point, projected on the tangent plane. rest_positions [S, N, 3] m, head frame."""

    def __init__(self, rest_positions: np.ndarray, radius_m: float):
        p = np.asarray(rest_positions, dtype=np.float64)
        if p.ndim != 3 or p.shape[-1] != 3 or p.shape[1] < 2:
            raise ConfigError(f"HairFlow: expected rest positions [S, N>=2, 3], received shape {p.shape}")
        delta = (p[:, 1:] - p[:, :-1]).reshape(-1, 3)
        length = np.linalg.norm(delta, axis=-1)
        keep = length > 1e-9
        self._tangents = delta[keep] / length[keep, None]  # [M, 3] unit, root -> tip
        self._tree = cKDTree((0.5 * (p[:, 1:] + p[:, :-1])).reshape(-1, 3)[keep])
        self.radius_m = radius_m

    def heading(self, point: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Unit flow direction tangent to the scalp at `point` (normal: unit outward), and its source:
        "hair" (segments within the radius), "gravity" (no hair there: down the slope), or (None, "none") on
        the crown of a bald patch, where neither defines one."""
        near = self._tree.query_ball_point(point, self.radius_m)
        if near:
            v = _tangential(self._tangents[near].sum(axis=0), normal)
            if v is not None:
                return v, "hair"
        v = _tangential(-_UP, normal)
        return (v, "gravity") if v is not None else (None, "none")


def check_stroke(stroke: Stroke, plan_config: "PlanConfig | None" = None) -> "CheckedTrajectory":
    """The robot stack's check of a stroke: IK, timing and every safety rule (`hairbot.robot.plan_stroke`).
    Returns the `CheckedTrajectory`; raises `StrokeRejected` with reason "unreachable", "timing" or
    "safety:<rule>". The one place the data generator calls the robot layer."""
    from hairbot.robot import plan_stroke
    from hairbot.robot.timing import TimingError

    try:
        return plan_stroke(stroke, config=plan_config)
    except UnreachablePose as exc:
        raise StrokeRejected("unreachable", str(exc)) from None
    except TimingError as exc:
        raise StrokeRejected("timing", str(exc)) from None
    except SafetyViolation as exc:
        raise StrokeRejected(f"safety:{exc.rule}", str(exc)) from None


class StrokeSampler:
    """Samples checked combing strokes over one hairstyle.

    rest_positions: [S, N, 3] m, the neat hairstyle (its flow guides cleaning strokes); dt: the simulator's
    step, s (tool tracks are sampled at it); tool_path: see the module docstring; plan_config: the robot
    stack's `PlanConfig` (None: its defaults).
    """

    def __init__(
        self,
        config: StrokeSamplerConfig,
        rest_positions: np.ndarray,
        dt: float,
        *,
        tool_path: ToolPath = "arm",
        head: HeadModel | None = None,
        plan_config: "PlanConfig | None" = None,
    ):
        self.config = config.validate()
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"StrokeSampler: expected a simulator step dt > 0 s, received {dt!r}")
        if tool_path not in ("arm", "stroke"):
            raise ConfigError(f"StrokeSampler: tool_path must be 'arm' or 'stroke', received {tool_path!r}")
        self.dt = dt
        self.tool_path = tool_path
        self.head = head or default_head()
        self.plan_config = plan_config
        self.flow = HairFlow(rest_positions, config.flow_radius_m)
        self._allowed = np.array([HeadRegion[r] for r in config.allowed_regions], dtype=np.int8)

    def sample(self, rng: np.random.Generator) -> SampledStroke:
        """Draw candidates until one passes every check. Raises StrokeSamplingError after `max_attempts`."""
        rejections: list[str] = []
        for attempt in range(1, self.config.max_attempts + 1):
            try:
                kind, stroke, params = self._candidate(rng)
                tips, axes = self._tool_track(stroke)
                if (len(tips) - 1) * self.dt > self.config.max_duration_s:
                    raise StrokeRejected("too_slow", f"{(len(tips) - 1) * self.dt:.1f} s")
            except StrokeRejected as exc:
                rejections.append(exc.reason)
                continue
            params.update(attempts=attempt, duration_s=(len(tips) - 1) * self.dt, tool_path=self.tool_path)
            tips.setflags(write=False)
            axes.setflags(write=False)
            return SampledStroke(
                kind=kind, stroke=stroke, tool_tips=tips, tool_axes=axes, params=params, rejections=tuple(rejections)
            )
        counts = {r: rejections.count(r) for r in sorted(set(rejections))}
        raise StrokeSamplingError(
            f"no stroke passed the checks in {self.config.max_attempts} candidates (rejections: {counts}); "
            "widen StrokeSamplerConfig or check the robot layout"
        )

    # --------------------------------------------------------------------------------------- candidates
    def _candidate(self, rng: np.random.Generator) -> tuple[MotionKind, Stroke, dict]:
        """One candidate stroke and its parameters (region check included, robot check not)."""
        cfg = self.config
        start, normal = self.head.sample_surface(1, rng, HeadRegion.SCALP)
        start, normal = start[0], normal[0]
        kind: MotionKind = (
            "clean"
            if rng.random() < cfg.clean_fraction
            else cfg.mess_directions[int(rng.integers(len(cfg.mess_directions)))]
        )
        flow, flow_source = self.flow.heading(start, normal)
        if flow is None:
            kind = "random"
        jitter = math.radians(rng.uniform(-cfg.heading_jitter_deg, cfg.heading_jitter_deg))
        if kind == "random":
            heading = _rotate(_tangential(_any_perpendicular(normal), normal), normal, rng.uniform(0.0, 2.0 * math.pi))
        else:
            turn = {"clean": 0.0, "against": math.pi, "across": math.pi / 2 * (1 if rng.random() < 0.5 else -1)}
            heading = _rotate(flow, normal, turn[kind] + jitter)
        length = rng.uniform(*cfg.length_m)
        depth = rng.uniform(*cfg.depth_m)
        speed = rng.uniform(*cfg.speed_m_s)
        tilt = math.radians(rng.uniform(*cfg.tilt_deg))
        azimuth = math.radians(rng.uniform(-cfg.tilt_azimuth_deg, cfg.tilt_azimuth_deg))

        # Great-circle arc about the cranium centre, from the start along the heading, `length` long; cut short
        # where it leaves the allowed regions (a cleaning stroke runs down to the hairline and stops there).
        d0 = start - CRANIUM_CENTER
        radius = float(np.linalg.norm(d0))
        pivot = np.cross(d0 / radius, heading)
        pivot /= np.linalg.norm(pivot)
        angles = np.linspace(0.0, length / radius, max(8, math.ceil(length / REGION_CHECK_STEP_M) + 1))
        surface, _ = scalp_path(np.stack([_rotate(d0, pivot, a) for a in angles]), self.head, 0.0)
        labels = head_regions(surface)
        inside = np.isin(labels, self._allowed)
        stop = len(angles) if inside.all() else int(np.argmin(inside))
        if stop < len(angles):
            if angles[max(stop - 1, 0)] * radius < cfg.length_m[0]:
                raise StrokeRejected(f"region:{HeadRegion(int(labels[stop])).name}")
        d1 = _rotate(d0, pivot, angles[stop - 1])
        base = scalp_stroke(self.head, d0, d1, depth=depth, approach=cfg.approach_m, poses=cfg.poses, speed_m_s=speed)
        normals = base.axes  # scalp_stroke holds the axis along the outward normal
        stroke = Stroke(tips=base.tips, axes=_lean(normals, tilt, azimuth), duration_s=base.duration_s)
        path = base.tips[1:-1]
        params = {
            "kind": kind,
            "start_m": start.tolist(),
            "heading": heading.tolist(),
            "flow_source": flow_source,
            "length_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
            "depth_m": depth,
            "speed_m_s": speed,
            "tilt_deg": math.degrees(tilt),
            "tilt_azimuth_deg": math.degrees(azimuth),
            "approach_m": cfg.approach_m,
            "cut_at_region_border": bool(stop < len(angles)),
        }
        return kind, stroke, params

    def _tool_track(self, stroke: Stroke) -> tuple[np.ndarray, np.ndarray]:
        """Check the stroke with the robot stack; the tool poses at k * dt from the chosen source.
        -> (tips [L, 3] m, unit axes [L, 3])."""
        checked = check_stroke(stroke, self.plan_config)
        if self.tool_path == "stroke":
            track = stroke.track
        else:
            rows = checked.segment("stroke")
            track = ToolTrack(
                checked.t[rows] - checked.t[rows][0], checked.tool_tip_head[rows], checked.tool_axis_head[rows]
            )
        steps = max(1, math.ceil(track.stop / self.dt - 1e-9))
        return track.at(np.minimum(np.arange(steps + 1) * self.dt, track.stop))


# ------------------------------------------------------------------------------------------------ geometry
def _tangential(v: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """v projected on the plane normal to `normal`, unit; None when (nearly) parallel to it."""
    t = v - (v @ normal) * normal
    n = np.linalg.norm(t)
    return t / n if n > 1e-6 * max(1.0, np.linalg.norm(v)) else None


def _any_perpendicular(n: np.ndarray) -> np.ndarray:
    return np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of v about the unit axis by angle (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * (axis @ v) * (1.0 - c)


def _lean(normals: np.ndarray, tilt: float, azimuth: float) -> np.ndarray:
    """Tool axes: each outward normal leaned by `tilt` toward a tangent direction carried along the path.
    normals [T, 3] unit -> [T, 3] unit.

    At the first pose the lean points toward +z projected on the tangent plane (toward +y on the crown, where
    that projection vanishes), turned by `azimuth` about the normal; every later pose takes the previous lean
    direction projected on its own tangent plane (discrete parallel transport). So the comb keeps its attitude
    to the path, as a hand holds it: re-aiming at +z at every pose would swing the lean half a turn where a
    stroke crosses the crown, and the wrist with it."""
    out = np.empty_like(normals)
    d = _tangential(_UP, normals[0])
    if d is None:
        d = _tangential(np.array([0.0, 1.0, 0.0]), normals[0])
    d = _rotate(d, normals[0], azimuth)
    for k, n in enumerate(normals):
        carried = _tangential(d, n)
        if carried is not None:
            d = carried
        out[k] = math.cos(tilt) * n + math.sin(tilt) * d
    return out
