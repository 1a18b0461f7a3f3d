"""The rule-based baseline planner: combing strokes from orientation differences, no dynamics model.

Paper, appendix "More Details on Closed-loop Hair Styling" (the baseline of Kim et al. 2025, reimplemented
there "to the best of our understanding"): compute a 2D orientation difference map between the current and goal
states, sample 300 points weighted by the difference, extract for each the strand it lies on back to its root
(through the current orientations) and the target strand from that root (through the goal's), derive the tool
motion along the target strand and lift it back to 3D. Ours, step by step:

    map        the scalp as a 2D image over (polar, azimuth), the coordinates of the action space
               (`hairbot.planning.actions`): each pixel's ray from the cranium centre meets the scalp; the hair
               a camera sees there is the outermost occupied voxel along the outward normal (within
               `view_depth_m`), its orientation projected on the scalp's tangent plane, an angle in [0, 180)
               degrees from the action space's forward tangent (orientations are lines, not arrows)
    difference the angle between the current and goal lines (0..90 degrees); 90 where only one has hair
    sample    `points` pixels, with probability proportional to the difference (pixels below
               `min_difference_deg` excluded), seeded
    backward  from each sample along the current lines toward the root (the way up the head: hair grows from
               the crown down), `trace_step_m` per step, until no hair, the map's edge or `max_trace_m`
    target    from that root point along the goal lines, downward, for at most the action space's longest stroke
    stroke    starts at the root point and combs toward the target strand's end: polar, azimuth, heading and
               length of the action space's parameters; depth, speed and tilt the middle of their ranges
    choose    candidates by the difference their target strand passes over (summed), best first, each also with
               the tool leaned at the ends of its range and at 60 % of the length; the first that passes the
               robot checks (`ActionSpace.check`) is executed

The baseline sees no strands and predicts nothing: `PlanResult.predicted_state` is the current state and its
`cost` NaN. Angles in degrees, lengths in m, head frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError, require
from hairbot.head import CRANIUM_CENTER, default_head
from hairbot.planning.actions import PARAMETERS, ActionConfig, ActionSpace, _unit, forward_tangent
from hairbot.planning.cost import CostConfig, StrandCost
from hairbot.planning.planner import PlanningError, PlanResult
from hairbot.state.grid import HairState
from hairbot.stroke import scalp_path

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(kw_only=True, frozen=True)
class RuleBasedConfig:
    """The baseline's map, sampling and tracing, and the action bounds and robot checks it plans within."""

    points: int = 300
    """Points sampled from the difference map (the paper's 300)."""
    map_step_deg: float = 2.0
    """Pixel size of the scalp map in polar and azimuth, degrees."""
    view_depth_m: float = 0.08
    """How far out along the scalp normal the visible hair is looked for, m."""
    min_difference_deg: float = 15.0
    """Pixels whose lines differ by less are not sampled, degrees."""
    trace_step_m: float = 0.004
    """Step of the strand traces along the scalp, m."""
    max_trace_m: float = 0.06
    """Longest backward trace, m (half the longest stroke: the target strand from there passes back over
    the sampled point's region)."""
    max_checks: int = 36
    """Strokes given to the robot checks at most: the candidates best first, each with its fallbacks."""
    seed: int = 0
    """Seed of the point sampling."""
    actions: ActionConfig = field(default_factory=ActionConfig)
    """Action bounds (the stroke is clipped into them) and how a stroke is built."""
    robot: object | None = None
    """The robot layer's `PlanConfig` for the feasibility checks (None: its defaults)."""

    def validate(self) -> "RuleBasedConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(isinstance(self.points, int) and self.points >= 1, "points", "an int >= 1")
        need(0.25 <= self.map_step_deg <= 10.0, "map_step_deg", "in [0.25, 10] degrees")
        need(0.0 < self.view_depth_m <= 0.3, "view_depth_m", "in (0, 0.3] m")
        need(0.0 <= self.min_difference_deg < 90.0, "min_difference_deg", "in [0, 90) degrees")
        need(0.0 < self.trace_step_m <= 0.05, "trace_step_m", "in (0, 0.05] m")
        need(self.max_trace_m >= self.trace_step_m, "max_trace_m", ">= trace_step_m")
        need(isinstance(self.max_checks, int) and self.max_checks >= 1, "max_checks", "an int >= 1")
        self.actions.validate()
        return self


class ScalpMap:
    """The scalp as an image over (polar, azimuth) pixels within the action bounds: each pixel's scalp point,
    outward normal, tangent basis (forward, left) and the voxels along its normal on a state's grid."""

    def __init__(self, config: RuleBasedConfig, grid, head=None):
        self.config = config
        self.head = head or default_head()
        a = config.actions
        step = config.map_step_deg
        self.polar = np.arange(a.polar_deg[0], a.polar_deg[1] + 1e-9, step)  # [P] degrees
        self.azimuth = np.arange(a.azimuth_deg[0], a.azimuth_deg[1] + 1e-9, step)  # [A]
        pol, az = np.meshgrid(np.radians(self.polar), np.radians(self.azimuth), indexing="ij")
        rays = np.stack([np.cos(pol), np.sin(pol) * np.sin(az), np.sin(pol) * np.cos(az)], -1)
        surface, normal = scalp_path(rays.reshape(-1, 3), self.head, 0.0)
        self.surface = surface.reshape(rays.shape)  # [P, A, 3] m
        self.normal = normal.reshape(rays.shape)
        self.forward = forward_tangent(az, self.normal)
        self.left = np.cross(self.normal, self.forward)  # heading +90 degrees
        self.grid = grid
        depth = np.arange(1, max(2, math.ceil(config.view_depth_m / grid.voxel_m)) + 1) * grid.voxel_m
        samples = self.surface[:, :, None] + self.normal[:, :, None] * depth[:, None]  # [P, A, K, 3]
        self._index, self._inside = grid.world_to_index(samples)

    @property
    def shape(self) -> tuple[int, int]:
        return self.surface.shape[:2]

    def visible_lines(self, state: HairState) -> tuple[np.ndarray, np.ndarray]:
        """The outermost hair along each pixel's normal -> (3D line directions [P, A, 3], has hair [P, A])."""
        s = state.to_numpy()
        i, j, k = (self._index[..., c] for c in range(3))
        occupied = s.occupancy[i, j, k] & self._inside  # [P, A, K]
        has = occupied.any(-1)
        outer = occupied.shape[-1] - 1 - np.argmax(occupied[..., ::-1], axis=-1)  # last occupied sample
        pick = tuple(np.take_along_axis(c, outer[..., None], -1)[..., 0] for c in (i, j, k))
        lines = s.orientation[pick].astype(np.float64)
        return np.where(has[..., None], lines, 0.0), has

    def angles(self, lines: np.ndarray, has: np.ndarray) -> np.ndarray:
        """Line angles in the tangent planes [P, A], degrees in [0, 180) from forward (NaN: no hair, or a line
        along the normal)."""
        x, y = (lines * self.forward).sum(-1), (lines * self.left).sum(-1)
        angle = np.degrees(np.arctan2(y, x)) % 180.0
        return np.where(has & (np.hypot(x, y) > 0.2), angle, np.nan)

    def pixels_of(self, points: np.ndarray) -> np.ndarray:
        """[M, 2] int (polar, azimuth) pixel whose ray passes nearest each head-frame point [M, 3]; -1 outside
        the map."""
        d = _unit(np.asarray(points, float) - CRANIUM_CENTER)
        polar = np.degrees(np.arccos(np.clip(d[:, 0], -1.0, 1.0)))
        azimuth = np.degrees(np.arctan2(d[:, 1], d[:, 2]))
        step = self.config.map_step_deg
        p = np.round((polar - self.polar[0]) / step).astype(np.int64)
        a = np.round((azimuth - self.azimuth[0]) / step).astype(np.int64)
        inside = (p >= 0) & (p < len(self.polar)) & (a >= 0) & (a < len(self.azimuth))
        return np.where(inside[:, None], np.stack([p, a], -1), -1)


def line_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between lines of angles a and b (degrees, undirected) in [0, 90]; 90 where exactly one is NaN,
    0 where both are."""
    d = np.abs(a - b) % 180.0
    d = np.minimum(d, 180.0 - d)
    one = np.isnan(a) != np.isnan(b)
    return np.where(one, 90.0, np.where(np.isnan(a) & np.isnan(b), 0.0, d))


class RuleBasedPlanner:
    """The baseline of the module docstring, with `Planner`'s interface: `plan(state, strands)` -> PlanResult.

    goal: an unbatched `HairState`; q_start: the arm's configuration [6] rad the stroke starts from (None: the
    home keyframe); set `planner.q_start` after executing a plan.
    """

    def __init__(
        self,
        goal: HairState,
        config: RuleBasedConfig | None = None,
        *,
        q_start=None,
        head=None,
        cost: CostConfig | None = None,
    ):
        self.config = cfg = (config or RuleBasedConfig()).validate()
        if not isinstance(goal, HairState) or goal.batch_shape:
            raise ConfigError("RuleBasedPlanner: expected an unbatched HairState goal")
        self.space = ActionSpace(cfg.actions, head=head, plan_config=cfg.robot)
        self.map = ScalpMap(cfg, goal.grid, self.space.head)
        self.goal = goal
        self.cost = StrandCost(goal, cost or CostConfig())
        """CD_strand to the goal (`StrandCost`): what the episode measures; the baseline does not optimise it."""
        goal_lines, goal_has = self.map.visible_lines(goal)
        self._goal_lines, self._goal_angles = goal_lines, self.map.angles(goal_lines, goal_has)
        self.q_start = q_start
        self._rng = np.random.default_rng(cfg.seed)

    def difference(self, state: HairState) -> np.ndarray:
        """[P, A] degrees: the difference map between `state` and the goal."""
        lines, has = self.map.visible_lines(state)
        return line_difference(self.map.angles(lines, has), self._goal_angles)

    def plan(self, state: HairState, strands: np.ndarray | None = None) -> PlanResult:
        """The next stroke from `state` (unbatched, on the goal's grid; strands unused). Raises PlanningError
        when the maps agree everywhere or no candidate passes the robot checks."""
        start = time.perf_counter()
        cfg = self.config
        ranked = self.candidates(state)
        tries = [(v, score) for params, score in ranked for v in self._variants(params)][: cfg.max_checks]
        for params, score in tries:
            checked = self.space.check(params, self.q_start)
            if checked is not None:
                return PlanResult(
                    stroke=self.space.decode(params[None])[0],
                    params=params.copy(),
                    trajectory=checked,
                    predicted_state=state,
                    predicted_strands=None,
                    cost=float("nan"),
                    objective=-score,
                    sequence=params[None].copy(),
                    sample_costs=-np.array([[c[1] for c in ranked]]),
                    wall_s=time.perf_counter() - start,
                )
        stats = self.space.stats
        raise PlanningError(
            f"RuleBasedPlanner: none of {len(tries)} candidate strokes passed the robot "
            f"checks (rejections {dict(stats.rejections)})"
        )

    def _variants(self, params: np.ndarray) -> list[np.ndarray]:
        """A candidate and its fallbacks for the robot checks, in order: the tool leaned at the middle, the
        most and the least of the tilt range, then each at 60 % of the length (a stroke that ends before the
        face or the ears)."""
        a = self.config.actions
        tilt, length = PARAMETERS.index("tilt_deg"), PARAMETERS.index("length_m")
        out = []
        for scale in (1.0, 0.6):
            for lean in (0.5 * sum(a.tilt_deg), a.tilt_deg[1], a.tilt_deg[0]):
                v = params.copy()
                v[tilt], v[length] = lean, max(a.length_m[0], params[length] * scale)
                out.append(v)
        return out

    def candidates(self, state: HairState) -> list[tuple[np.ndarray, float]]:
        """The candidate strokes for `state` before the robot checks, best first: (action parameters [7], the
        difference in degrees their target strand passes over, summed). Raises PlanningError when the maps
        agree everywhere."""
        if not isinstance(state, HairState) or state.batch_shape or state.grid != self.goal.grid:
            raise ConfigError("RuleBasedPlanner: expected an unbatched HairState on the goal's grid")
        cfg, m = self.config, self.map
        lines, has = m.visible_lines(state)
        diff = line_difference(m.angles(lines, has), self._goal_angles)
        weight = np.where(diff >= cfg.min_difference_deg, diff, 0.0).ravel()
        if weight.sum() <= 0.0:
            raise PlanningError("RuleBasedPlanner: the current and goal orientation maps agree everywhere")
        picks = np.unique(self._rng.choice(weight.size, size=cfg.points, p=weight / weight.sum()))
        samples = m.surface.reshape(-1, 3)[picks]
        back, alive = self._trace(samples, lines, cfg.max_trace_m, upward=True)
        roots = back[np.arange(len(back)), _last(alive)]
        # Target strands from the traced roots, and from the sampled points themselves (where the current hair
        # gives no way back, or the stroke from the root is not feasible).
        paths, alive = self._trace(np.concatenate([roots, samples]), self._goal_lines, cfg.actions.length_m[1], False)
        return self._rank(paths, alive, diff)

    # ------------------------------------------------------------------------------------------ tracing
    def _rank(self, paths: np.ndarray, alive: np.ndarray, diff: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Candidate strokes along the target strands paths [M, T, 3] (alive [M, T]) -> (action parameters [7],
        the difference the strand passes over), best first, one per distinct stroke."""
        cfg, m, a = self.config, self.map, self.config.actions
        pixels = m.pixels_of(paths.reshape(-1, 3)).reshape(paths.shape[:2] + (2,))
        valid = alive & (pixels[..., 0] >= 0)
        scores = np.where(valid, diff[pixels[..., 0].clip(0), pixels[..., 1].clip(0)], 0.0).sum(1)
        out: dict[bytes, tuple[np.ndarray, float]] = {}
        for k in np.argsort(-scores):
            steps = int(valid[k].sum())
            if steps < 2 or not valid[k, 0]:
                continue
            first, path = tuple(pixels[k, 0]), paths[k, :steps]
            normal, forward, left = m.normal[first], m.forward[first], m.left[first]
            chord = path[-1] - path[0]
            chord = chord - (chord @ normal) * normal
            values = {
                "polar_deg": m.polar[first[0]],
                "azimuth_deg": m.azimuth[first[1]],
                "heading_deg": math.degrees(math.atan2(chord @ left, chord @ forward)),
                "length_m": float(np.clip(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum(), *a.length_m)),
                "depth_m": 0.5 * sum(a.depth_m),
                "speed_m_s": 0.5 * sum(a.speed_m_s),
                "tilt_deg": 0.5 * sum(a.tilt_deg),
            }
            params = np.array([values[n] for n in PARAMETERS], dtype=np.float64)
            out.setdefault(np.round(params, 6).tobytes(), (params, float(scores[k])))
            if len(out) >= cfg.max_checks:
                break
        return list(out.values())

    def _trace(
        self, points: np.ndarray, lines: np.ndarray, max_m: float, upward: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Scalp points from each of points [M, 3] along the map's lines, `trace_step_m` apart, up the head
        (toward the root) or down it, keeping the direction of travel -> (paths [M, T, 3], alive [M, T]: a
        trace stops where there is no hair or line, at the map's edge or after max_m)."""
        cfg, m = self.config, self.map
        steps = max(1, int(max_m / cfg.trace_step_m))
        paths = np.repeat(np.asarray(points, float)[:, None], steps + 1, axis=1)
        alive = np.zeros(paths.shape[:2], dtype=bool)
        alive[:, 0] = True
        heading = np.zeros_like(paths[:, 0])
        for t in range(steps):
            at = paths[:, t]
            pixel = m.pixels_of(at)
            ok = alive[:, t] & (pixel[:, 0] >= 0)
            i, j = pixel[:, 0].clip(0), pixel[:, 1].clip(0)
            normal = m.normal[i, j]
            line = lines[i, j] - (lines[i, j] * normal).sum(-1, keepdims=True) * normal
            norm = np.linalg.norm(line, axis=-1)
            ok &= norm > 0.2
            line = line / np.maximum(norm, 1e-12)[:, None]
            # Up (or down) the head where the line has a clear vertical part, else on in the direction of travel.
            climb = (line * (_UP - (normal @ _UP)[:, None] * normal)).sum(-1)
            vertical = np.abs(climb) > 0.3 if t else np.ones(len(line), dtype=bool)
            sign = np.where(vertical, np.where((climb >= 0.0) == upward, 1.0, -1.0), 1.0)
            sign = np.where(vertical, sign, np.where((line * heading).sum(-1) >= 0.0, 1.0, -1.0))
            heading = np.where(ok[:, None], sign[:, None] * line, heading)
            ahead, _ = scalp_path(at + heading * cfg.trace_step_m - CRANIUM_CENTER, m.head, 0.0)
            paths[:, t + 1] = np.where(ok[:, None], ahead, at)
            alive[:, t + 1] = ok
        return paths, alive


def _last(alive: np.ndarray) -> np.ndarray:
    """Index of the last alive step of each row of alive [M, T] (row 0 is always alive)."""
    return alive.shape[1] - 1 - np.argmax(alive[:, ::-1], axis=1)
