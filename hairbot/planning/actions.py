"""The planner's action: one combing stroke over the scalp, as 7 continuous parameters, and its feasibility.

Paper, appendix "More Details on Closed-loop Hair Styling": the planner samples "3D tool motions". Here a
motion is the dataset sampler's stroke (`hairbot.data.strokes`): approach along the outward normal, comb along
a great-circle arc about the cranium centre with the tip `depth` above the scalp, lift off. Its parameters
(`PARAMETERS`, bounds in `ActionConfig`):

    polar_deg    start ray from the cranium centre, angle from the head's +x axis (through the ears: both
                 poles are ears, so the coordinates have no singularity on the scalp)
    azimuth_deg  the ray's turn about +x, from the crown (+z, 0) toward the face (+y, +90); the back is < 0
    heading_deg  comb direction in the scalp's tangent plane at the start, turned (right hand, about the
                 outward normal) from the "forward" tangent (the direction of growing azimuth): 0 combs toward
                 the face, 180 toward the nape; periodic
    length_m     arc length along the scalp (approach and lift-off excluded), m
    depth_m      tip height above the scalp while combing, m
    speed_m_s    commanded tip speed, m/s
    tilt_deg     lean of the tool axis from the normal toward the head's up direction, carried along the path

`ActionSpace.decode` turns a batch [B, 7] into `Stroke`s (the scalp rays of the whole batch are traced
together); `prefilter` is the cheap check (the comb path stays over `allowed_regions`, the sampler's region
rule, without cutting); `check` is the robot layer's (`plan_stroke` from an arm configuration: IK, timing,
every safety rule; cached by parameters and start configuration).

The face margin is the robot layer's face_keepout rule (`hairbot.robot.safety.check_face_keepout`: every
point of the arm, tool and camera at least `SafetyConfig.face_margin_m` from the face, wherever its nearest
head point is), which `plan_stroke` runs with the rest; a stroke it rejects counts as "face_margin" in
`CheckStats.rejections`. `ActionConfig.face_margin_m` reaches it: the space's `PlanConfig` asks the larger of
it and the given `PlanConfig`'s own margin.
"""

from __future__ import annotations

import math
from collections import Counter, OrderedDict
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import torch

from hairbot.errors import ConfigError, SafetyViolation, UnreachablePose, require, require_range
from hairbot.head import CRANIUM_CENTER, HeadModel, HeadRegion, default_head, head_regions
from hairbot.stroke import STROKE_SMOOTHING_DEGREE, Stroke, scalp_path

if TYPE_CHECKING:
    from hairbot.robot import CheckedTrajectory, PlanConfig

PARAMETERS = ("polar_deg", "azimuth_deg", "heading_deg", "length_m", "depth_m", "speed_m_s", "tilt_deg")
"""Names of the action parameters, in the order of the last axis of a parameter tensor."""
PERIODIC = ("heading_deg",)
"""Parameters that wrap around their range instead of being clipped to it."""
REJECTION_REASONS = {"face_keepout": "face_margin"}
"""`CheckStats.rejections` names of some robot safety rules (the rest count as "safety:<rule>"): the face rule
counts as "face_margin" however it is reached."""
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(kw_only=True, frozen=True)
class ActionConfig:
    """Bounds of the stroke parameters (low, high) and how a stroke is built and checked."""

    polar_deg: tuple[float, float] = (30.0, 150.0)
    """Start ray's angle from +x (90: the mid-sagittal plane), degrees; the ears lie outside the range."""
    azimuth_deg: tuple[float, float] = (-135.0, 65.0)
    """Start ray's turn about +x from the crown toward the face, degrees (the nape's hairline to the forehead's)."""
    heading_deg: tuple[float, float] = (-180.0, 180.0)
    """Comb direction from the forward tangent, degrees (periodic)."""
    length_m: tuple[float, float] = (0.04, 0.12)
    """Arc length along the scalp, m (the dataset sampler's range)."""
    depth_m: tuple[float, float] = (0.005, 0.015)
    """Tip height above the scalp while combing, m (the sampler's range)."""
    speed_m_s: tuple[float, float] = (0.04, 0.12)
    """Tip speed, m/s (the sampler's range; the near-head cap is 0.15)."""
    tilt_deg: tuple[float, float] = (20.0, 50.0)
    """Tool lean toward the head's up direction, degrees (the sampler's range)."""
    approach_m: float = 0.03
    """Put-down and lift-off along the normal, m."""
    poses: int = 16
    """Comb poses along the arc."""
    allowed_regions: tuple[str, ...] = ("SCALP",)
    """`HeadRegion` names the whole comb path must lie over (else the prefilter rejects the action)."""
    region_step_m: float = 0.004
    """Spacing of the prefilter's region checks along the longest arc, m."""
    max_duration_s: float = 12.0
    """Longest accepted stroke segment of the checked trajectory, s (the sampler's "too_slow")."""
    cache_size: int = 4096
    """Robot checks remembered (parameters and start configuration -> result)."""
    face_margin_m: float = 0.02
    """Least distance from the arm, tool and camera to the face, m: the robot check's
    `SafetyConfig.face_margin_m` is the larger of this and the `PlanConfig`'s own (it can tighten the robot
    layer's rule, never loosen it; 0: the robot layer's margin as given)."""

    def validate(self) -> "ActionConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        for name, lo, hi in (
            ("polar_deg", 1.0, 179.0),
            ("azimuth_deg", -180.0, 180.0),
            ("heading_deg", -180.0, 180.0),
            ("length_m", 0.005, 0.3),
            ("depth_m", 0.0, 0.05),
            ("speed_m_s", 1e-3, 0.15),
            ("tilt_deg", 0.0, 80.0),
        ):
            require_range(self, name, lo, hi)
        need(0.0 < self.approach_m <= 0.2, "approach_m", "in (0, 0.2] m")
        need(self.poses >= 2, "poses", ">= 2")
        need(
            len(self.allowed_regions) > 0 and all(r in HeadRegion.__members__ for r in self.allowed_regions),
            "allowed_regions",
            f"names of {list(HeadRegion.__members__)}",
        )
        need(self.region_step_m > 0, "region_step_m", "> 0 m")
        need(self.max_duration_s > 0, "max_duration_s", "> 0 s")
        need(self.cache_size >= 0, "cache_size", ">= 0")
        need(math.isfinite(self.face_margin_m) and self.face_margin_m >= 0, "face_margin_m", "a finite value >= 0 m")
        return self

    @property
    def bounds(self) -> np.ndarray:
        """[2, 7] (low, high) of every parameter, in `PARAMETERS` order."""
        return np.array([getattr(self, n) for n in PARAMETERS], dtype=np.float64).T


@dataclass
class CheckStats:
    """What the robot checks did: checks run, cache hits, and the rejection reasons counted."""

    checked: int = 0
    feasible: int = 0
    cache_hits: int = 0
    prefiltered: int = 0
    """Actions the prefilter saw."""
    prefilter_passed: int = 0
    rejections: Counter = field(default_factory=Counter)

    @property
    def feasible_rate(self) -> float:
        """Feasible fraction of the robot checks run (NaN before any)."""
        return self.feasible / self.checked if self.checked else float("nan")


class ActionSpace:
    """The stroke parameter space: bounds, decode to strokes, the prefilter and the cached robot check.

    plan_config: the robot layer's `PlanConfig` (None: its defaults), with its face margin raised to
    `ActionConfig.face_margin_m` where that is larger (`self.plan_config` is the one used); head: the head model
    (None: the default).
    """

    def __init__(
        self,
        config: ActionConfig | None = None,
        *,
        head: HeadModel | None = None,
        plan_config: PlanConfig | None = None,
    ):
        self.config = (config or ActionConfig()).validate()
        self.head = head or default_head()
        self.plan_config = _with_face_margin(plan_config, self.config.face_margin_m)
        self.names = PARAMETERS
        b = self.config.bounds
        self.lower = torch.tensor(b[0], dtype=torch.float64)  # [D]
        self.upper = torch.tensor(b[1], dtype=torch.float64)  # [D]
        self.periodic = torch.tensor([n in PERIODIC for n in PARAMETERS])  # [D] bool
        self._allowed = np.array([HeadRegion[r] for r in self.config.allowed_regions], dtype=np.int8)
        self._region_points = max(8, math.ceil(self.config.length_m[1] / self.config.region_step_m) + 1)
        fit = np.linspace(-1.0, 1.0, self.config.poses)
        self._fit = np.polynomial.legendre.legvander(fit, min(STROKE_SMOOTHING_DEGREE, self.config.poses - 1))
        self._cache: OrderedDict[bytes, CheckedTrajectory | str] = OrderedDict()
        self.stats = CheckStats()

    @property
    def dim(self) -> int:
        return len(PARAMETERS)

    def index(self, name: str) -> int:
        """Position of a parameter on the last axis; ConfigError listing the names for an unknown one."""
        if name not in PARAMETERS:
            raise ConfigError(f"ActionSpace: unknown parameter {name!r}; valid: {', '.join(PARAMETERS)}")
        return PARAMETERS.index(name)

    def center(self) -> torch.Tensor:
        """[D] the middle of every range."""
        return 0.5 * (self.lower + self.upper)

    # --------------------------------------------------------------------------------------- geometry
    def _start(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p [B, D] -> (start ray d0 [B, 3] from the cranium centre to the scalp, pivot [B, 3] unit, arc angle [B])."""
        polar, azim, heading = (np.radians(p[:, i]) for i in range(3))
        ray = np.stack([np.cos(polar), np.sin(polar) * np.sin(azim), np.sin(polar) * np.cos(azim)], axis=-1)
        surface, normal = scalp_path(ray, self.head, 0.0)  # [B, 3]
        comb = _rotate(forward_tangent(azim, normal), normal, heading)
        d0 = surface - CRANIUM_CENTER
        radius = np.linalg.norm(d0, axis=-1)
        pivot = _unit(np.cross(d0 / radius[:, None], comb))
        return d0, pivot, p[:, 3] / radius

    def _arc(self, d0: np.ndarray, pivot: np.ndarray, angle: np.ndarray, count: int) -> np.ndarray:
        """Scalp surface points of `count` rays along each arc -> (points, normals) [B, count, 3]."""
        t = np.linspace(0.0, 1.0, count)
        rays = _rotate(d0[:, None], pivot[:, None], angle[:, None] * t)  # [B, count, 3]
        points, normals = scalp_path(rays.reshape(-1, 3), self.head, 0.0)
        return points.reshape(rays.shape), normals.reshape(rays.shape)

    def prefilter(self, params: torch.Tensor | np.ndarray) -> np.ndarray:
        """[B, D] -> [B] bool: the whole comb path lies over the allowed regions (checked every
        `region_step_m` or closer). Cheap: one batched ray trace, no IK."""
        p = _as_numpy(params)
        d0, pivot, angle = self._start(p)
        points, _ = self._arc(d0, pivot, angle, self._region_points)
        ok = np.isin(head_regions(points), self._allowed).all(axis=-1)
        self.stats.prefiltered += len(ok)
        self.stats.prefilter_passed += int(ok.sum())
        return ok

    def decode(self, params: torch.Tensor | np.ndarray) -> list[Stroke]:
        """[B, D] parameters -> B strokes (head frame), as the dataset sampler builds them: the arc's surface
        points and normals smoothed along it (`hairbot.stroke.scalp_stroke`), the tip `depth` above the scalp,
        put-down and lift-off along the normal, the tool axis leaned by `tilt` and carried along the path."""
        p = _as_numpy(params)
        cfg = self.config
        d0, pivot, angle = self._start(p)
        surface, normals = self._arc(d0, pivot, angle, cfg.poses)  # [B, P, 3]
        values = np.concatenate([surface, normals], -1).transpose(1, 0, 2).reshape(cfg.poses, -1)  # [P, B*6]
        coef, *_ = np.linalg.lstsq(self._fit, values, rcond=None)  # one fit: every arc has the same parameter
        smooth = (self._fit @ coef).reshape(cfg.poses, len(p), 6).transpose(1, 0, 2)
        surface, normals = smooth[..., :3], _unit(smooth[..., 3:])
        tips = surface + normals * p[:, 4, None, None]
        tips = np.concatenate(
            [tips[:, :1] + normals[:, :1] * cfg.approach_m, tips, tips[:, -1:] + normals[:, -1:] * cfg.approach_m], 1
        )
        normals = np.concatenate([normals[:, :1], normals, normals[:, -1:]], 1)
        axes = _lean(normals, np.radians(p[:, 6]))
        return [Stroke.from_tips(tips[b], axes[b], float(p[b, 5])) for b in range(len(p))]

    # ------------------------------------------------------------------------------------ robot check
    def check(self, params: torch.Tensor | np.ndarray, q_start: np.ndarray | None = None) -> CheckedTrajectory | None:
        """The robot layer's verdict on one action [D] from q_start [6] rad (None: the home keyframe): its
        `CheckedTrajectory`, or None when IK, timing, a safety rule or the duration limit rejects it. Cached."""
        from hairbot.robot import plan_stroke
        from hairbot.robot.timing import TimingError

        p = _as_numpy(params).reshape(-1)
        q = None if q_start is None else np.asarray(q_start, dtype=np.float64)
        key = np.round(p, 9).tobytes() + (b"home" if q is None else np.round(q, 9).tobytes())
        if key in self._cache:
            self._cache.move_to_end(key)
            self.stats.cache_hits += 1
            hit = self._cache[key]
            return None if isinstance(hit, str) else hit
        stroke = self.decode(p[None])[0]
        self.stats.checked += 1
        try:
            checked = plan_stroke(stroke, q, config=self.plan_config)
            rows = checked.segment("stroke")
            duration = float(checked.t[rows][-1] - checked.t[rows][0])
            result: CheckedTrajectory | str = checked if duration <= self.config.max_duration_s else "too_slow"
        except UnreachablePose:
            result = "unreachable"
        except TimingError:
            result = "timing"
        except SafetyViolation as exc:
            result = REJECTION_REASONS.get(exc.rule, f"safety:{exc.rule}")
        if isinstance(result, str):
            self.stats.rejections[result] += 1
        else:
            self.stats.feasible += 1
        if self.config.cache_size:
            self._cache[key] = result
            while len(self._cache) > self.config.cache_size:
                self._cache.popitem(last=False)
        return None if isinstance(result, str) else result


# ------------------------------------------------------------------------------------------------ helpers
def _with_face_margin(plan_config: PlanConfig | None, face_margin_m: float) -> PlanConfig | None:
    """plan_config with its safety face margin raised to face_margin_m (m) where that is larger (a copy; the
    given one is left alone). None stays None when the defaults already ask as much."""
    from hairbot.robot import PlanConfig

    base = plan_config if plan_config is not None else PlanConfig()
    if face_margin_m <= base.safety.face_margin_m:
        return plan_config
    return replace(base, safety=replace(base.safety, face_margin_m=face_margin_m))


def _as_numpy(params: torch.Tensor | np.ndarray) -> np.ndarray:
    p = params.detach().cpu().numpy() if isinstance(params, torch.Tensor) else np.asarray(params)
    p = np.atleast_2d(p.astype(np.float64))
    if p.ndim != 2 or p.shape[-1] != len(PARAMETERS) or not np.isfinite(p).all():
        raise ConfigError(f"ActionSpace: expected finite parameters [B, {len(PARAMETERS)}], got shape {p.shape}")
    return p


def forward_tangent(azimuth: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The "forward" tangents [..., 3] of `heading_deg` (heading 0): the direction of growing azimuth (rad
    [...]) projected on the scalp's tangent planes (outward normals [..., 3]), unit."""
    forward = np.stack([np.zeros_like(azimuth), np.cos(azimuth), -np.sin(azimuth)], axis=-1)  # d ray / d azimuth
    return _unit(forward - (forward * normal).sum(-1, keepdims=True) * normal)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of v [..., 3] about unit axes [..., 3] by angles [...] rad (broadcast)."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    return v * c + np.cross(axis, v) * s + axis * (axis * v).sum(-1, keepdims=True) * (1.0 - c)


def _tangential(v: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """v [..., 3] projected on the planes normal to `normal`, unit, and whether it was defined [...]."""
    t = v - (v * normal).sum(-1, keepdims=True) * normal
    n = np.linalg.norm(t, axis=-1)
    return t / np.maximum(n, 1e-12)[..., None], n > 1e-6


def _lean(normals: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """Tool axes [B, T, 3]: each outward normal leaned by tilt [B] rad toward a tangent direction carried along
    the path (the dataset sampler's rule with no azimuth turn: +z projected on the first pose's tangent
    plane, +y on the crown, then projected pose to pose)."""
    d, ok = _tangential(np.broadcast_to(_UP, normals[:, 0].shape), normals[:, 0])
    alt, _ = _tangential(np.broadcast_to(np.array([0.0, 1.0, 0.0]), normals[:, 0].shape), normals[:, 0])
    d = np.where(ok[:, None], d, alt)
    c, s = np.cos(tilt)[:, None], np.sin(tilt)[:, None]
    out = np.empty_like(normals)
    for k in range(normals.shape[1]):
        carried, ok = _tangential(d, normals[:, k])
        d = np.where(ok[:, None], carried, d)
        out[:, k] = c * normals[:, k] + s * d
    return out
