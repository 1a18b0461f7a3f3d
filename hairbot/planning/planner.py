"""`Planner`: MPPI over combing strokes with a dynamics model and the strand-level cost to a goal state.

Paper, "Model-based Robot Hair Styling System" and appendix "More Details on Closed-loop Hair Styling": given
the current state and the goal, sample candidate actions, roll the dynamics model out over a two-step
horizon, weight the candidates by the strand-level distance of their predicted states to the goal, and
return the first action of the optimised sequence. One `plan()` (K samples, H steps, D = 7 parameters):

    for each iteration:
        samples [K, H, D] around the mean; the prefilter (scalp regions) redraws rejected ones
        predict H steps for the accepted samples (batched: one `predict` call per horizon step)
        objective [K] = mean over the H predicted states of CD_strand to the goal (+ optional penalties)
        the robot check (IK, timing, safety from `q_start`) on the samples that carry the weight, lazily
        MPPI update of the mean
    the updated mean is evaluated and checked too; the best robot-checked sequence seen wins

The returned stroke always passed the robot layer (`CheckedTrajectory`), or `PlanningError` is raised.
Afterwards the mean is shifted by one step (warm start). Later horizon steps are robot-checked only with
`check_steps="all"` (from the end configuration of the step before); by default they pass the prefilter
only, since the loop re-plans them anyway.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import torch

from hairbot.dynamics.protocol import DynamicsModel
from hairbot.errors import ConfigError, HairbotError, require
from hairbot.planning.actions import ActionConfig, ActionSpace
from hairbot.planning.cost import CostConfig, StrandCost, has_hair
from hairbot.planning.mppi import MPPI, MPPIConfig, lazy_confirm
from hairbot.state.grid import HairState
from hairbot.stroke import Stroke

if TYPE_CHECKING:
    from hairbot.robot import CheckedTrajectory, PlanConfig


class PlanningError(HairbotError):
    """No sampled stroke passed the robot checks (or none could be evaluated)."""


@dataclass(kw_only=True, frozen=True)
class PlannerConfig:
    """Everything a `Planner` needs besides the dynamics model and the goal."""

    mppi: MPPIConfig = field(default_factory=MPPIConfig)
    """The sampling optimiser (the paper's 48 samples, two-step horizon)."""
    actions: ActionConfig = field(default_factory=ActionConfig)
    """Bounds of the stroke parameters."""
    cost: CostConfig = field(default_factory=CostConfig)
    """The strand-level cost and its optional penalties."""
    robot: PlanConfig | None = None
    """The robot layer's `PlanConfig` for the feasibility checks (None: its defaults)."""
    check_steps: Literal["first", "all"] = "first"
    """Which horizon steps the robot layer checks: the executed one, or every one (chained)."""
    initial: tuple[float, ...] | None = None
    """The mean's initial action (None: the middle of every range), `actions.PARAMETERS` order."""

    def validate(self) -> "PlannerConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(isinstance(self.mppi, MPPIConfig), "mppi", "an MPPIConfig")
        need(isinstance(self.actions, ActionConfig), "actions", "an ActionConfig")
        need(isinstance(self.cost, CostConfig), "cost", "a CostConfig")
        need(self.check_steps in ("first", "all"), "check_steps", "'first' or 'all'")
        self.mppi.validate()
        self.actions.validate()
        self.cost.validate()
        return self


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What one `plan()` chose and why."""

    stroke: Stroke
    """The stroke to execute (head frame), robot-checked."""
    params: np.ndarray
    """[D] its action parameters (`actions.PARAMETERS` order)."""
    trajectory: CheckedTrajectory
    """The robot layer's checked joint trajectory for it, from the planner's `q_start`."""
    predicted_state: HairState
    """The state the model predicts after the stroke (unbatched)."""
    predicted_strands: np.ndarray | None
    """[S, N, 3] m, the predicted strands after it (models that simulate them; else None)."""
    cost: float
    """Cost of the predicted state to the goal (CD_strand, m, plus the stroke's penalties)."""
    objective: float
    """The optimised horizon objective of the chosen sequence (mean cost over its predicted states)."""
    sequence: np.ndarray
    """[H, D] the chosen action sequence (the first is executed)."""
    sample_costs: np.ndarray
    """[iterations, K] every sample's objective (inf: rejected by the prefilter or the robot check)."""
    wall_s: float
    """Wall time of the plan, s."""


class Planner:
    """Plans the next combing stroke toward `goal` with `dynamics`.

    goal: an unbatched `HairState` on the model's grid, with hair. q_start: the arm's configuration [6] rad
    the stroke starts from (None: the home keyframe); set `planner.q_start` after executing a plan.
    """

    def __init__(
        self,
        dynamics: DynamicsModel,
        goal: HairState,
        config: PlannerConfig | None = None,
        *,
        q_start: np.ndarray | None = None,
    ):
        self.config = cfg = (config or PlannerConfig()).validate()
        if not isinstance(dynamics, DynamicsModel):
            raise ConfigError(f"Planner: expected a DynamicsModel, got {type(dynamics).__name__}")
        if not isinstance(goal, HairState):
            raise ConfigError(f"Planner: expected the goal as a HairState, got {type(goal).__name__}")
        if goal.grid != dynamics.grid:
            raise ConfigError(
                f"Planner: the goal's grid {goal.grid.shape} at {goal.grid.voxel_m} m (origin {goal.grid.origin_m}) "
                f"differs from the model's {dynamics.grid.shape} at {dynamics.grid.voxel_m} m "
                f"(origin {dynamics.grid.origin_m})"
            )
        if dynamics.needs_strands and not hasattr(dynamics, "predict_with_strands"):
            raise ConfigError(f"Planner: {dynamics.name} simulates strands but has no predict_with_strands")
        self.dynamics = dynamics
        self.space = ActionSpace(cfg.actions, plan_config=cfg.robot)
        self.cost = StrandCost(goal, cfg.cost, device=dynamics.device)
        initial = None if cfg.initial is None else torch.tensor(cfg.initial, dtype=torch.float64)
        self.mppi = MPPI(cfg.mppi, self.space.lower, self.space.upper, self.space.periodic, initial=initial)
        self.q_start = None if q_start is None else np.asarray(q_start, dtype=np.float64)
        self._check_all = cfg.check_steps == "all"
        # Resolved once: how a horizon step is predicted, and whether strokes are scored.
        self._step = self._step_strands if dynamics.needs_strands else self._step_states
        self._penalty = self.cost.stroke_penalty if self.cost.uses_strokes else _no_penalty

    def reset(self) -> None:
        """Forget the warm start: the mean back to the initial action, the noise back to its seed."""
        self.mppi.reset()

    # ------------------------------------------------------------------------------------------- plan
    def plan(
        self, state: HairState, strands: np.ndarray | None = None, proposals: np.ndarray | None = None
    ) -> PlanResult:
        """The next stroke from `state` (unbatched, on the model's grid; strands [S, N, 3] m head frame for a
        model that simulates them). proposals [M, D]: first actions to try among the first iteration's samples
        (they replace its last M samples' first step, clipped into the bounds; M below the sample count less
        the mean), e.g. `RuleBasedPlanner.candidates`. Raises PlanningError when no sampled stroke passes the
        robot checks."""
        start = time.perf_counter()
        state, strands = self._check_inputs(state, strands)
        cfg = self.config.mppi
        best: dict | None = None
        history = []
        for iteration in range(cfg.iterations):
            samples, accepted = self.mppi.sample(self._accept)
            if iteration == 0 and proposals is not None and len(proposals):
                samples, accepted = self._with_proposals(samples, accepted, proposals)
            objective, first = self._evaluate(state, strands, samples, accepted)
            feasible = lambda k, u=samples: self._trajectory(u[k]) is not None  # noqa: E731
            objective = lazy_confirm(objective, feasible, cfg.temperature, cfg.weight_tolerance)
            history.append(objective.numpy())
            k = int(torch.argmin(objective))
            if math.isfinite(float(objective[k])) and (best is None or float(objective[k]) < best["objective"]):
                best = {"sequence": samples[k], "objective": float(objective[k]), **first(k)}
            self.mppi.update(samples, objective)
        mean = self.mppi.mean[None]
        if bool(torch.as_tensor(self._accept(mean))[0]) and self._trajectory(mean[0]) is not None:
            objective, first = self._evaluate(state, strands, mean, torch.ones(1, dtype=torch.bool))
            if best is None or float(objective[0]) < best["objective"]:
                best = {"sequence": mean[0], "objective": float(objective[0]), **first(0)}
        if best is None:
            stats = self.space.stats
            raise PlanningError(
                f"Planner: no sampled stroke passed the robot checks ({stats.checked} checked, rejections "
                f"{dict(stats.rejections)}, {stats.prefiltered - stats.prefilter_passed} off the allowed regions)"
            )
        self.mppi.shift()
        sequence = best["sequence"]
        return PlanResult(
            stroke=self.space.decode(sequence[:1])[0],
            params=sequence[0].numpy().copy(),
            trajectory=self._trajectory(sequence),
            predicted_state=best["state"],
            predicted_strands=best["strands"],
            cost=best["cost"],
            objective=best["objective"],
            sequence=sequence.numpy().copy(),
            sample_costs=np.stack(history),
            wall_s=time.perf_counter() - start,
        )

    def _check_inputs(self, state: HairState, strands: np.ndarray | None) -> tuple[HairState, np.ndarray | None]:
        if not isinstance(state, HairState) or state.batch_shape:
            got = type(state).__name__ if not isinstance(state, HairState) else f"batch {state.batch_shape}"
            raise ConfigError(f"Planner.plan: expected one HairState, got {got}")
        if state.grid != self.dynamics.grid:
            raise ConfigError(
                f"Planner.plan: the state's grid {state.grid.shape} at {state.grid.voxel_m} m differs from the "
                f"model's {self.dynamics.grid.shape} at {self.dynamics.grid.voxel_m} m"
            )
        if not bool(has_hair(state)):
            raise ConfigError("Planner.plan: the state has no hair (no occupied voxel)")
        if self.dynamics.needs_strands:
            if strands is None:
                raise ConfigError(f"Planner.plan: {self.dynamics.name} simulates the strands; pass strands=[S, N, 3]")
            strands = np.asarray(strands, dtype=np.float32)
            if strands.ndim != 3 or strands.shape[-1] != 3:
                raise ConfigError(f"Planner.plan: expected strands [S, N, 3], got shape {strands.shape}")
        return state.to_torch(self.dynamics.device), strands

    def _with_proposals(
        self, samples: torch.Tensor, accepted: torch.Tensor, proposals: np.ndarray
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """samples [K, H, D] with the last M first actions replaced by proposals [M, D] (clipped), re-checked."""
        p = torch.as_tensor(np.asarray(proposals, dtype=np.float64), dtype=samples.dtype)
        lead = 1 if self.config.mppi.include_mean else 0
        if p.ndim != 2 or p.shape[1] != samples.shape[-1] or len(p) > len(samples) - lead:
            raise ConfigError(
                f"Planner.plan: expected proposals [M <= {len(samples) - lead}, {samples.shape[-1]}], got "
                f"{tuple(p.shape)}"
            )
        samples, accepted = samples.clone(), torch.as_tensor(accepted, dtype=torch.bool).clone()
        m = len(p)
        samples[-m:, 0] = self.mppi.clip(p[:, None].expand(-1, samples.shape[1], -1))[:, 0]
        accepted[-m:] = torch.as_tensor(self._accept(samples[-m:]), dtype=torch.bool)
        return samples, accepted

    def _accept(self, samples: torch.Tensor) -> np.ndarray:
        """[M, H, D] -> [M] bool: every step's comb path over the allowed regions (the cheap check)."""
        m, h, d = samples.shape
        return self.space.prefilter(samples.reshape(m * h, d)).reshape(m, h).all(-1)

    def _trajectory(self, sequence: torch.Tensor) -> CheckedTrajectory | None:
        """The robot check of a sequence [H, D]: the first step's trajectory from q_start (chained over every
        step with check_steps="all"), or None when a checked step is infeasible. Cached by the action space."""
        first = checked = self.space.check(sequence[0], self.q_start)
        for step in sequence[1:] if self._check_all else ():
            if checked is None:
                break
            checked = self.space.check(step, checked.q[-1])
        return first if checked is not None else None

    def _step_states(self, states: HairState, strokes: list[Stroke], strands: None) -> tuple[HairState, None]:
        return self.dynamics.predict(states, strokes), None

    def _step_strands(
        self, states: HairState, strokes: list[Stroke], strands: np.ndarray
    ) -> tuple[HairState, np.ndarray]:
        return self.dynamics.predict_with_strands(states, strokes, strands=strands)

    def _evaluate(self, state: HairState, strands: np.ndarray | None, samples: torch.Tensor, accepted: torch.Tensor):
        """Roll the model out over the horizon for the accepted samples -> (objective [K] float64, inf where
        not accepted; first(k) -> the first predicted step of sample k: state, strands, cost)."""
        count, horizon = samples.shape[:2]
        rows = accepted.nonzero().squeeze(-1)
        objective = torch.full((count,), math.inf, dtype=torch.float64)
        if len(rows) == 0:
            return objective, lambda k: {}
        b = len(rows)
        states = HairState(
            occupancy=state.occupancy[None].expand(b, *state.occupancy.shape),
            orientation=state.orientation[None].expand(b, *state.orientation.shape),
            grid=state.grid,
        )
        x = None if strands is None else np.repeat(strands[None], b, axis=0)
        costs, kept = [], {}
        for h in range(horizon):
            strokes = self.space.decode(samples[rows, h])
            states, x = self._step(states, strokes, x)
            costs.append(self.cost(states).cpu() + self._penalty(strokes))
            if h == 0:
                kept = {"states": states, "strands": x, "cost": costs[0]}
        objective[rows] = torch.stack(costs, -1).mean(-1)
        slot = torch.full((count,), -1, dtype=torch.long)
        slot[rows] = torch.arange(b)

        def first(k: int) -> dict:
            i = int(slot[k])
            s = kept["states"]
            return {
                "state": HairState(occupancy=s.occupancy[i], orientation=s.orientation[i], grid=s.grid),
                "strands": None if kept["strands"] is None else kept["strands"][i],
                "cost": float(kept["cost"][i]),
            }

        return objective, first


def _no_penalty(strokes: list[Stroke]) -> float:
    return 0.0
