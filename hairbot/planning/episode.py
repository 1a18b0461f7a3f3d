"""One closed-loop, goal-conditioned hair styling episode in simulation: mess a hairstyle, plan and comb it back.

Paper, "Closed-loop Goal-conditioned Hair Styling" and appendix "More Details on Closed-loop Hair Styling":

    goal      the hairstyle's neat state: its strands settled under gravity (or with gravity off its rest
              strands), voxelized (oracle, as the paper does in simulation)
    initial   the same hairstyle messed by the case's random strokes against its flow (`cases`), each executed
              by the arm in the coupled MuJoCo + Warp scene (`HairScene`, `SimExecutor`)
    loop      observe (the scene's strands, voxelized) -> `Planner.plan(state, strands)` (again, up to
              `replans` times, while the best plan predicts no improvement: ours) -> execute the chosen
              stroke's robot-checked trajectory in the scene, from where the arm stands (`planner.q_start` is
              the scene arm's configuration), the hair left `settle_s` to come to rest -> relative error
              CD_strand(current, goal) / CD_strand(initial, goal)
    stop      the relative error below the case's threshold (success), `max_steps` steps (the paper's 15), no
              robot-feasible stroke (`PlanningError`), or the executor aborting a stroke (the hair force limit)

The hair's gravity is on ("always", the paper's (0, 0, -5) m/s^2) by default (`gravity_mode`): the procedural
rest shape is no equilibrium under gravity (with the preset's scheduling a disturbed strand sags from it, out
of the comb's reach), so the hairstyle is first settled under gravity (`hairbot.planning.settle`) and the
settled strands are both the goal and the scene's starting hair, the solver keeping the procedural shape as
its rest shape; a disturbed strand then falls back toward the goal. "off" keeps the procedural shape as goal.
CD_strand is the planner's cost (`StrandCost`: strand segments traced through the voxel states), so the
relative error is the quantity the planner minimises. Every executed trajectory, the messing strokes' too,
passed the robot layer's checks (`plan_stroke` from the scene arm's configuration); the arm goes from one
stroke's retreat pose straight to the next stroke's approach, checked as part of that stroke's trajectory.
Deterministic for a seed on the CPU: the messing generator is seeded by (case seed, `seed`), MPPI by `seed`.

    episode = Episode(EpisodeConfig(style="bob_fringe", case="easy"))
    episode.mess()                  # the initial state (optional: step() messes first)
    while not episode.done:
        episode.step()
    result = episode.result()       # EpisodeResult: relative errors, strokes, strands, ...
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from hairbot.errors import HairbotError, SafetyViolation, UnreachablePose, require
from hairbot.planning.cases import CASES, MessCase, mess_case
from hairbot.planning.planner import Planner, PlannerConfig, PlanningError, PlanResult
from hairbot.planning.rule_based import RuleBasedConfig, RuleBasedPlanner
from hairbot.planning.settle import SETTLE_DAMPING, SETTLE_S, settle_strands
from hairbot.sim.config import GravityMode, SimConfig
from hairbot.state.grid import GridConfig, HairState
from hairbot.state.points import VOXEL_POINTS
from hairbot.state.voxelize import voxelize_strands
from hairbot.stroke import Stroke

if TYPE_CHECKING:
    from hairbot.executors.base import ExecutionResult

DynamicsName = Literal["simulator", "identity", "learned"]
MethodName = Literal["mppi", "rule_based"]
MESS_ATTEMPTS = 20
"""Sampled messing strokes tried per case stroke before giving up (a stroke the sampler checked from the home
pose may be infeasible from where the arm stands)."""


class EpisodeError(HairbotError):
    """An episode could not be set up (the messing strokes failed, or left the hair at its goal)."""


@dataclass(kw_only=True, frozen=True)
class EpisodeConfig:
    """One closed-loop episode: the hairstyle, the case, the planner and the simulation around them."""

    style: str = "bob_fringe"
    """Hairstyle preset (`hairbot styles --list`): its neat rest shape is the goal."""
    case: str = "easy"
    """How messy the initial state is: easy | medium | hard (`hairbot.planning.cases`)."""
    seed: int = 0
    """Episode seed: the messing strokes (with the case's seed) and the MPPI noise (replaces planner.mppi.seed)."""
    strands: int = 100
    """Strands of the hairstyle."""
    vertices: int = 16
    """Vertices per strand."""
    preset: str = "cpu-small"
    """Simulator preset of the scene's hair and of the simulator dynamics."""
    device: str = "cpu"
    """Warp device of the scene's hair and of the simulator dynamics."""
    gravity_mode: GravityMode | None = "always"
    """The hair's gravity in the scene and in the simulator dynamics. "always" (default): the paper's gravity
    on every strand; the hairstyle is first settled under it (`settle_s_gravity`) and the settled strands are
    the goal and the scene's starting hair (the solver's rest shape stays the procedural one), so a disturbed
    strand falls back toward the goal (measured, `hairbot demo` defaults: 275 s, final relative error 0.966,
    best 0.834). "off": combed hair stays where the comb leaves it, as styled hair does, so the procedural
    rest shape is the goal and a state combing can reach (same demo: 35 s, 0.665). None: the preset's
    ("scheduled": a strand sags once disturbed, so nearly every stroke, a cleaning one too, moves the hair
    further from the neat rest shape; measured on bob_fringe, 16 sampled cleaning strokes: 1 of 16 lowered
    the error, by 0.7 %)."""
    settle_s_gravity: float = SETTLE_S
    """With gravity "always": the longest the hairstyle settles under gravity before the episode, simulated s
    (it stops once every particle is slower than 1 mm/s); 0: no settling (the procedural shape is the goal)."""
    method: MethodName = "mppi"
    """The planner: "mppi" (`Planner`, over `dynamics`) or "rule_based" (`RuleBasedPlanner`, the paper's
    baseline: orientation differences, no model; `dynamics` and `replans` unused)."""
    perception: Literal["oracle", "estimated"] = "oracle"
    """What the planner sees after each stroke: "oracle" (the scene's strands voxelized, as the paper in
    simulation) or "estimated" (`perception_views` rendered wrist-camera views through
    `hairbot.perception.SimulatedCapture`). The relative error is measured on the oracle state either way; the
    goal is the oracle state, and the simulator dynamics start from the scene's strands."""
    perception_views: int = 8
    """Views of the "estimated" perception."""
    guided: int = 0
    """MPPI: samples of each plan's first iteration replaced by the rule-based planner's best candidate
    strokes (ours: the orientation difference map points MPPI at the messed regions; 0: plain MPPI)."""
    dynamics: DynamicsName = "simulator"
    """The planner's model: the strand simulator (exact; slow), identity (the no-model floor) or learned (the
    `model` weights; the episode's states then live on the model's grid, whatever `grid` says)."""
    model: str = "cpu-small"
    """With dynamics "learned": a shipped model name or a weights / `hairbot train` run folder
    (`LearnedDynamics.load`)."""
    max_steps: int = 15
    """Planning steps at most (the paper's budget of 15)."""
    threshold: float | None = None
    """Success threshold of the relative error (None: the case's, the paper's 0.90 / 0.70 / 0.70)."""
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """MPPI, action bounds, cost and robot checks (its mppi.seed is replaced by `seed`)."""
    grid: GridConfig = field(default_factory=GridConfig)
    """The voxel grid of the observed states, the goal and the model (the paper's 64 x 64 x 128)."""
    voxel_points: int | None = VOXEL_POINTS
    """Points the strands are down-sampled to before voxelizing (None: all; the paper's 50K)."""
    settle_s: float = 0.5
    """Simulated time the scene goes on after each executed trajectory (arm holding), s: the hair comes to rest."""
    simulator_settle_s: float = 0.3
    """The simulator dynamics' settle time after a predicted stroke, s."""
    replans: int = 2
    """Plans again (the MPPI noise moving on) while the best plan's predicted cost is not below the current
    state's, at most this many times; the best plan found is executed either way (ours: few samples)."""

    def validate(self) -> "EpisodeConfig":
        from hairbot.hair.styles import style_config

        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(self.case in CASES, "case", f"one of {', '.join(CASES)}")
        need(isinstance(self.seed, int), "seed", "an int")
        need(isinstance(self.strands, int) and self.strands >= 1, "strands", "an int >= 1")
        need(isinstance(self.vertices, int) and self.vertices >= 2, "vertices", "an int >= 2")
        need(self.method in ("mppi", "rule_based"), "method", "'mppi' or 'rule_based'")
        need(self.perception in ("oracle", "estimated"), "perception", "'oracle' or 'estimated'")
        need(isinstance(self.perception_views, int) and self.perception_views >= 2, "perception_views", "an int >= 2")
        lead = 1 if self.planner.mppi.include_mean else 0
        need(
            isinstance(self.guided, int) and 0 <= self.guided <= self.planner.mppi.num_samples - lead,
            "guided",
            f"an int in [0, {self.planner.mppi.num_samples - lead}] (MPPI's samples less the mean)",
        )
        need(self.dynamics in ("simulator", "identity", "learned"), "dynamics", "'simulator', 'identity' or 'learned'")
        need(isinstance(self.max_steps, int) and self.max_steps >= 1, "max_steps", "an int >= 1")
        need(
            self.threshold is None or (math.isfinite(self.threshold) and 0.0 < self.threshold <= 1.0),
            "threshold",
            "None or in (0, 1]",
        )
        need(isinstance(self.replans, int) and self.replans >= 0, "replans", "an int >= 0")
        need(isinstance(self.planner, PlannerConfig), "planner", "a PlannerConfig")
        need(isinstance(self.grid, GridConfig), "grid", "a GridConfig")
        need(self.voxel_points is None or self.voxel_points >= 1, "voxel_points", "None or >= 1")
        need(math.isfinite(self.settle_s) and self.settle_s >= 0.0, "settle_s", "a finite value >= 0 s")
        need(
            math.isfinite(self.settle_s_gravity) and self.settle_s_gravity >= 0.0,
            "settle_s_gravity",
            "a finite value >= 0 s",
        )
        need(
            math.isfinite(self.simulator_settle_s) and self.simulator_settle_s >= 0.0,
            "simulator_settle_s",
            "a finite value >= 0 s",
        )
        need(
            self.gravity_mode in (None, "scheduled", "always", "off"),
            "gravity_mode",
            "None, 'scheduled', 'always' or 'off'",
        )
        self.planner.validate()
        self.sim_config()
        style_config(self.style, num_strands=self.strands, num_vertices=self.vertices)
        return self

    def sim_config(self) -> SimConfig:
        """The hair solver's config: the preset, with `gravity_mode` when given."""
        sim = SimConfig.preset(self.preset)
        return sim if self.gravity_mode is None else sim.replace(gravity_mode=self.gravity_mode)

    @property
    def settles(self) -> bool:
        """Whether the hairstyle is settled under gravity first (gravity "always" and a settle time)."""
        return self.sim_config().gravity_mode == "always" and self.settle_s_gravity > 0.0

    @property
    def mess(self) -> MessCase:
        return mess_case(self.case)

    @property
    def success_threshold(self) -> float:
        return self.mess.threshold if self.threshold is None else self.threshold

    def settings(self) -> dict:
        """The settings that ran, JSON-ready (the planner's MPPI and action bounds, the sizes, the case)."""
        return {
            "style": self.style,
            "case": asdict(self.mess),
            "seed": self.seed,
            "strands": self.strands,
            "vertices": self.vertices,
            "preset": self.preset,
            "gravity_mode": self.sim_config().gravity_mode,
            "device": self.device,
            "method": self.method,
            "perception": self.perception,
            "perception_views": self.perception_views if self.perception == "estimated" else None,
            "guided": self.guided,
            "dynamics": self.dynamics,
            "model": self.model if self.dynamics == "learned" else None,
            "max_steps": self.max_steps,
            "threshold": self.success_threshold,
            "mppi": asdict(replace(self.planner.mppi, seed=self.seed)),
            "actions": asdict(self.planner.actions),
            "check_steps": self.planner.check_steps,
            "grid": asdict(self.grid),
            "voxel_points": self.voxel_points,
            "settle_s": self.settle_s,
            "settle_s_gravity": self.settle_s_gravity if self.settles else 0.0,
            "simulator_settle_s": self.simulator_settle_s,
            "replans": self.replans,
        }


@dataclass(frozen=True, eq=False)
class EpisodeStep:
    """One planning step: the plan, its execution in the scene and the hair after it."""

    index: int
    """1-based step number."""
    plan: PlanResult
    """The planner's choice (stroke, parameters, checked trajectory, predicted cost)."""
    execution: ExecutionResult
    """The scene's run of the checked trajectory."""
    strands: np.ndarray
    """[S, N, 3] m head frame, the hair after the stroke and the settle."""
    cd_strand_m: float
    """CD_strand of the observed state after the step to the goal, m."""
    relative_error: float
    """cd_strand_m over the initial state's."""
    plan_wall_s: float
    execute_wall_s: float


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """What an episode did: errors per step (the initial state's 1.0 first), the strokes, the hair."""

    config: EpisodeConfig
    threshold: float
    success: bool
    stopped: str
    """Why the loop ended: "success", "max_steps", "no feasible stroke: ..." or "aborted: ..."."""
    relative_error: list[float]
    """[steps + 1] relative errors, 1.0 (the initial state) first."""
    cd_strand_m: list[float]
    """[steps + 1] CD_strand to the goal, m, the initial state's first."""
    steps: list[EpisodeStep]
    mess_strokes: list[Stroke]
    """The strokes that messed the hair (executed in the scene)."""
    goal_strands: np.ndarray
    """[S, N, 3] m, the neat hairstyle."""
    initial_strands: np.ndarray
    """[S, N, 3] m, the messed hairstyle the loop starts from."""
    goal_state: HairState
    initial_state: HairState
    final_state: HairState
    mess_wall_s: float
    wall_s: float
    """Wall time of the messing and the loop, s."""

    @property
    def strokes(self) -> list[Stroke]:
        """The executed strokes, in order."""
        return [s.plan.stroke for s in self.steps]

    @property
    def plan_wall_s(self) -> list[float]:
        return [s.plan_wall_s for s in self.steps]

    @property
    def final_strands(self) -> np.ndarray:
        return self.steps[-1].strands if self.steps else self.initial_strands

    def to_json(self) -> dict:
        """The `episode.json` document (keys documented in `hairbot.demos.closed_loop`)."""
        from hairbot.planning.actions import PARAMETERS

        return {
            "style": self.config.style,
            "case": self.config.case,
            "seed": self.config.seed,
            "method": self.config.method,
            "dynamics": self.config.dynamics,
            "threshold": self.threshold,
            "success": self.success,
            "stopped": self.stopped,
            "steps": len(self.steps),
            "relative_error": list(self.relative_error),
            "final_relative_error": self.relative_error[-1],
            "cd_strand_m": list(self.cd_strand_m),
            "strokes": [s.to_json() for s in self.strokes],
            "plan_wall_s": self.plan_wall_s,
            "execute_wall_s": [s.execute_wall_s for s in self.steps],
            "plans": [
                {
                    "params": dict(zip(PARAMETERS, map(float, s.plan.params))),
                    "predicted_cost_m": s.plan.cost if math.isfinite(s.plan.cost) else None,  # None: no model
                    "objective_m": s.plan.objective,
                    "trajectory_s": float(s.plan.trajectory.t[-1]),
                    "checks_passed": bool(s.plan.trajectory.passed),
                    "executed": bool(s.execution.completed),
                }
                for s in self.steps
            ],
            "mess_strokes": [s.to_json() for s in self.mess_strokes],
            "mess_wall_s": self.mess_wall_s,
            "wall_s": self.wall_s,
            "settings": self.config.settings(),
        }


class Episode:
    """Runs one episode step by step (see the module docstring). Building it makes the scene, the goal and the
    planner; `mess()` executes the case's strokes; `step()` plans and executes one stroke."""

    def __init__(self, config: EpisodeConfig | None = None):
        from hairbot.hair.styles import make_hairstyle
        from hairbot.scene.hair_scene import HairScene

        self.config = cfg = (config or EpisodeConfig()).validate()
        self.learned = None
        """With dynamics "learned": the loaded model (its grid is the episode's)."""
        if cfg.dynamics == "learned" and cfg.method == "mppi":
            from hairbot.dynamics.learned import LearnedDynamics

            self.learned = LearnedDynamics.load(cfg.model)
        self.grid = self.learned.grid if self.learned is not None else cfg.grid
        """The grid of the observed states, the goal and the model."""
        self.capture = None
        """With perception "estimated": the simulated wrist camera whose estimate the planner sees."""
        if cfg.perception == "estimated":
            from hairbot.perception import PerceptionConfig, SimulatedCapture

            self.capture = SimulatedCapture(cfg.perception_views, perception=PerceptionConfig(grid=self.grid))
        self.case = cfg.mess
        self.threshold = cfg.success_threshold
        self.hair = make_hairstyle(cfg.style, num_strands=cfg.strands, num_vertices=cfg.vertices, seed=0)
        self.scene = HairScene(self.hair, cfg.sim_config(), device=cfg.device)
        self.goal_strands = self.hair.positions.copy()
        """[S, N, 3] m, the neat hairstyle: the procedural shape, or with gravity "always" that shape settled."""
        if cfg.settles:
            self.goal_strands = settle_strands(
                self.hair.positions,
                cfg.sim_config(),
                twist_gap=self.hair.twist_gap,
                device=cfg.device,
                max_s=cfg.settle_s_gravity,
                damping=SETTLE_DAMPING,  # the damped settle: the physical preset's hair keeps ringing undamped
            )
            self.scene.set_hair_positions(self.goal_strands)
        self.goal = self.truth(self.goal_strands)
        self.planner = self._planner()
        self.guide = None
        """With `guided`: the rule-based planner whose candidates seed MPPI's samples."""
        if cfg.method == "mppi" and cfg.guided:
            rule = RuleBasedConfig(seed=cfg.seed, actions=cfg.planner.actions, robot=cfg.planner.robot)
            self.guide = RuleBasedPlanner(self.goal, rule, cost=cfg.planner.cost)
        self.mess_strokes: list[Stroke] = []
        self.steps: list[EpisodeStep] = []
        self.initial_strands: np.ndarray | None = None
        self.initial_state: HairState | None = None
        self.state: HairState | None = None
        self.errors: list[float] = []
        self.costs: list[float] = []
        self.stopped = ""
        self.mess_wall_s = 0.0
        self.loop_wall_s = 0.0

    def _planner(self) -> Planner | RuleBasedPlanner:
        cfg = self.config
        if cfg.method == "rule_based":
            rule = RuleBasedConfig(seed=cfg.seed, actions=cfg.planner.actions, robot=cfg.planner.robot)
            return RuleBasedPlanner(self.goal, rule, q_start=self.scene.arm_qpos, cost=cfg.planner.cost)
        planner_cfg = replace(cfg.planner, mppi=replace(cfg.planner.mppi, seed=cfg.seed))
        return Planner(self._dynamics(), self.goal, planner_cfg, q_start=self.scene.arm_qpos)

    def _proposals(self) -> np.ndarray | None:
        """[M, 7] the guide's best candidate strokes for the current state (M <= `guided`), or None."""
        try:
            ranked = self.guide.candidates(self.state)
        except PlanningError:
            return None
        return np.stack([params for params, _ in ranked[: self.config.guided]]) if ranked else None

    def _dynamics(self):
        from hairbot.dynamics.protocol import IdentityDynamics

        cfg = self.config
        if cfg.dynamics == "identity":
            return IdentityDynamics(grid=cfg.grid)
        if cfg.dynamics == "learned":
            return self.learned
        from hairbot.dynamics.simulator import SimulatorConfig, SimulatorDynamics

        sim = SimulatorConfig(
            sim=cfg.sim_config(),
            settle_s=cfg.simulator_settle_s,
            warp_device=cfg.device,
            voxel_points=cfg.voxel_points,
        )
        return SimulatorDynamics(self.hair.positions, grid=cfg.grid, config=sim, twist_gap=self.hair.twist_gap)

    # ------------------------------------------------------------------------------------------ observe
    def truth(self, strands: np.ndarray | None = None) -> HairState:
        """The oracle state: strands [S, N, 3] m head frame (None: the scene's), voxelized on the grid."""
        x = self.scene.hair_positions() if strands is None else strands
        return voxelize_strands(x, self.grid, num_points=self.config.voxel_points, seed=0)

    def observe(self, strands: np.ndarray | None = None) -> HairState:
        """What the planner sees of strands [S, N, 3] m head frame (None: the scene's): the oracle state, or
        with perception "estimated" the state estimated from the rendered views."""
        x = self.scene.hair_positions() if strands is None else strands
        return self.truth(x) if self.capture is None else self.capture.observe(x).state

    def cost(self, state: HairState) -> float:
        """CD_strand of a state to the goal, m (the planner's cost)."""
        return float(self.planner.cost(HairState.stack([state]))[0])

    # --------------------------------------------------------------------------------------------- mess
    def mess(self, on_stroke: Callable[[int, Stroke], None] | None = None) -> None:
        """Execute the case's messing strokes in the scene (once); the initial state and its error 1.0."""
        if self.initial_state is not None:
            return
        from hairbot.data.strokes import StrokeSampler, StrokeSamplerConfig

        start = time.perf_counter()
        cfg = self.config
        sampler = StrokeSampler(
            StrokeSamplerConfig(clean_fraction=0.0, mess_directions=("against",)),
            self.goal_strands,
            self.scene.dt,
            tool_path="stroke",
            plan_config=cfg.planner.robot,
        )
        rng = np.random.default_rng([self.case.seed, cfg.seed])
        for k in range(self.case.strokes):
            checked = None
            for _ in range(MESS_ATTEMPTS):
                sampled = sampler.sample(rng)
                checked = self._check(sampled.stroke)
                if checked is not None:
                    break
            if checked is None:
                raise EpisodeError(
                    f"episode: no messing stroke was feasible from the arm's pose in {MESS_ATTEMPTS} tries "
                    f"(stroke {k + 1} of the {self.case.name} case)"
                )
            result = self._execute(checked)
            if not result.completed:
                raise EpisodeError(f"episode: messing stroke {k + 1} aborted: {result.aborted_reason}")
            self.mess_strokes.append(sampled.stroke)
            if on_stroke is not None:
                on_stroke(k, sampled.stroke)
        self.initial_strands = self.scene.hair_positions()
        self.initial_state = self.truth(self.initial_strands)
        self.state = self.observe(self.initial_strands) if self.capture is not None else self.initial_state
        cost = self.cost(self.initial_state)
        if not (math.isfinite(cost) and cost > 0.0):
            raise EpisodeError(
                f"episode: the {self.case.name} case left {cfg.style} at its goal (CD_strand {cost:.3g} m); "
                "try another seed"
            )
        self.costs, self.errors = [cost], [1.0]
        self.mess_wall_s = time.perf_counter() - start

    def _check(self, stroke: Stroke):
        """`plan_stroke` from the scene arm's configuration, or None when the robot layer rejects it."""
        from hairbot.robot import plan_stroke
        from hairbot.robot.timing import TimingError

        try:
            return plan_stroke(stroke, self.scene.arm_qpos, config=self.config.planner.robot)
        except (UnreachablePose, TimingError, SafetyViolation):
            return None

    def _execute(self, checked) -> ExecutionResult:
        from hairbot.executors.sim import SimExecutor

        return SimExecutor(self.scene, settle_s=self.config.settle_s).execute(checked)

    # --------------------------------------------------------------------------------------------- loop
    @property
    def done(self) -> bool:
        return bool(self.stopped)

    def step(self) -> EpisodeStep | None:
        """Plan one stroke from the current observation and execute it; None once the episode has stopped."""
        self.mess()
        if self.done:
            return None
        start = time.perf_counter()
        self.planner.q_start = self.scene.arm_qpos
        strands = self.scene.hair_positions()
        now = self.costs[-1]
        plan = None
        for _ in range(1 if self.config.method == "rule_based" else self.config.replans + 1):
            try:
                if self.guide is None:
                    candidate = self.planner.plan(self.state, strands)
                else:
                    candidate = self.planner.plan(self.state, strands, proposals=self._proposals())
            except PlanningError as exc:
                if plan is None:
                    self.stopped = f"no feasible stroke: {exc}"
                    return None
                break
            if plan is None or candidate.cost < plan.cost:
                plan = candidate
            if plan.cost < now:
                break
        planned = time.perf_counter()
        execution = self._execute(plan.trajectory)
        executed = time.perf_counter()
        after = self.scene.hair_positions()
        self.state = self.observe(after)
        cost = self.cost(self.truth(after) if self.capture is not None else self.state)
        step = EpisodeStep(
            index=len(self.steps) + 1,
            plan=plan,
            execution=execution,
            strands=after,
            cd_strand_m=cost,
            relative_error=cost / self.costs[0],
            plan_wall_s=planned - start,
            execute_wall_s=executed - planned,
        )
        self.steps.append(step)
        self.costs.append(cost)
        self.errors.append(step.relative_error)
        if step.relative_error < self.threshold:
            self.stopped = "success"
        elif not execution.completed:
            self.stopped = f"aborted: {execution.aborted_reason}"
        elif len(self.steps) >= self.config.max_steps:
            self.stopped = "max_steps"
        self.loop_wall_s += time.perf_counter() - start
        return step

    def result(self) -> EpisodeResult:
        """The episode so far (messes the hair first if that has not happened)."""
        self.mess()
        return EpisodeResult(
            config=self.config,
            threshold=self.threshold,
            success=self.stopped == "success",
            stopped=self.stopped or "running",
            relative_error=list(self.errors),
            cd_strand_m=list(self.costs),
            steps=list(self.steps),
            mess_strokes=list(self.mess_strokes),
            goal_strands=self.goal_strands.copy(),
            initial_strands=self.initial_strands.copy(),
            goal_state=self.goal,
            initial_state=self.initial_state,
            final_state=self.truth() if self.capture is not None else self.state,
            mess_wall_s=self.mess_wall_s,
            wall_s=self.mess_wall_s + self.loop_wall_s,
        )


def run_episode(
    config: EpisodeConfig | None = None, *, on_step: Callable[[EpisodeStep], None] | None = None
) -> EpisodeResult:
    """Mess, then plan and execute until the episode stops; `on_step` is called after every step."""
    episode = Episode(config)
    episode.mess()
    while not episode.done:
        step = episode.step()
        if step is not None and on_step is not None:
            on_step(step)
    return episode.result()
