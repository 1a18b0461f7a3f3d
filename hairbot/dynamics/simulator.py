"""The simulator as a dynamics model: each predicted state is a rollout of the strand solver. Slow, but exact.

Paper, "Model-based Robot Hair Styling System": the planner rolls a dynamics model out; the simulator that made
the training data ("Hair Combing Simulation") is the upper bound every learned model approaches. For B states
with their strands [B, S, N, 3] (head frame) and B motions, `SimulatorDynamics` builds one batched
`HairSolver` (one world per sample, all sharing the neat hairstyle as rest shape), puts each world's strands
where the state has them (at rest: zero velocity; gravity per the config's mode: on for every strand with
"always", as the closed-loop episode runs it from hair settled under gravity, `hairbot.planning.settle`; off
with "off"; with "scheduled" on for strands already moved from rest, as the solver's scheduling would),
drives each comb through its stroke at the stroke's own timing, lets the hair settle `settle_s` (a world that
is done pauses while the others finish), and voxelizes the final strands on the model's grid
(`hairbot.state.voxelize_strands`). `predict_with_strands` also returns the final strands, which the next
horizon step needs.

Motions: the full `Stroke`s when given (as `motions`, or through `strokes=`); key poses (`Motions`) otherwise,
timed at `hairbot.stroke.DEFAULT_SPEED_M_S`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hairbot.dynamics.protocol import DynamicsModel, Motions
from hairbot.errors import ConfigError, require
from hairbot.head import HeadModel
from hairbot.sim.config import SimConfig
from hairbot.state.grid import GridConfig, HairState
from hairbot.state.motion import MotionConfig
from hairbot.state.points import VOXEL_POINTS
from hairbot.state.voxelize import voxelize_strands
from hairbot.stroke import Stroke


@dataclass(kw_only=True, frozen=True)
class SimulatorConfig:
    """How the simulator rolls a motion out."""

    sim: SimConfig = field(default_factory=lambda: SimConfig.preset("cpu-small"))
    """The solver's physics (default: the "cpu-small" preset)."""
    settle_s: float = 0.3
    """Simulated time after the stroke ends, s, for the hair to come to rest."""
    warp_device: str = "cpu"
    """Warp device the solver runs on ("cpu", "cuda:0")."""
    voxel_points: int | None = VOXEL_POINTS
    """Points the final strands are down-sampled to before voxelizing (None: all; the paper's 50K)."""
    voxel_seed: int = 0
    """Seed of that down-sampling (the same for every prediction: common random numbers)."""

    def validate(self) -> "SimulatorConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(isinstance(self.sim, SimConfig), "sim", "a SimConfig")
        self.sim.validate()
        need(math.isfinite(self.settle_s) and self.settle_s >= 0, "settle_s", "a finite value >= 0 s")
        need(self.voxel_points is None or self.voxel_points >= 1, "voxel_points", "None or >= 1")
        return self


class SimulatorDynamics(DynamicsModel):
    """Predicts by simulating. rest_positions: [S, N, 3] m, head frame, the neat hairstyle (the solver's rest
    shape; the states' strands must have its shape); twist_gap: the hairstyle's (None: the config's)."""

    name = "simulator"
    needs_strands = True

    def __init__(
        self,
        rest_positions: np.ndarray,
        *,
        grid: GridConfig = GridConfig(),
        motion: MotionConfig = MotionConfig(),
        config: SimulatorConfig | None = None,
        twist_gap: int | None = None,
        head: HeadModel | None = None,
    ):
        rest = np.asarray(rest_positions, dtype=np.float32)
        if rest.ndim != 3 or rest.shape[-1] != 3 or rest.shape[1] < 2 or not np.isfinite(rest).all():
            raise ConfigError(f"SimulatorDynamics: expected finite rest positions [S, N>=2, 3], got {rest.shape}")
        self.rest = rest
        self.grid = grid
        self.motion = motion
        self.config = (config or SimulatorConfig()).validate()
        self.twist_gap = twist_gap
        self.head = head
        self.last_steps = 0
        """Solver steps of the last prediction (the longest world's)."""

    def predict(
        self,
        states: HairState,
        motions: object,
        *,
        strands: np.ndarray | None = None,
        strokes: Sequence[Stroke] | None = None,
    ) -> HairState:
        """Next states [B]; see `predict_with_strands`."""
        return self.predict_with_strands(states, motions, strands=strands, strokes=strokes)[0]

    def predict_with_strands(
        self,
        states: HairState,
        motions: object,
        *,
        strands: np.ndarray | None,
        strokes: Sequence[Stroke] | None = None,
    ) -> tuple[HairState, np.ndarray]:
        """(next states [B] on `grid`, final strands [B, S, N, 3] float32 m head frame) for states [B], their
        strands [B, S, N, 3] and B motions (Strokes, or anything `Motions.coerce` takes; `strokes` overrides
        the key poses' timing with the full strokes)."""
        states = self.check_states(states)
        batch = states.batch_shape[0]
        if strokes is None and isinstance(motions, Stroke):
            strokes = [motions]
        elif strokes is None and isinstance(motions, (list, tuple)) and all(isinstance(m, Stroke) for m in motions):
            strokes = list(motions)
        if strokes is None:
            poses = Motions.coerce(motions, self.motion.num_poses)
            strokes = [Stroke.from_tips(t, a) for t, a in zip(poses.tips.numpy(), poses.axes.numpy())]
        strokes = list(strokes)
        if len(strokes) != batch:
            raise ConfigError(f"{self.name}.predict: {batch} states but {len(strokes)} motions")
        if strands is None:
            raise ConfigError(f"{self.name}.predict: this model simulates the strands; pass strands=[B, S, N, 3]")
        x = np.asarray(strands, dtype=np.float32)
        if x.shape != (batch, *self.rest.shape) or not np.isfinite(x).all():
            raise ConfigError(
                f"{self.name}.predict: expected finite strands [{batch}, {', '.join(map(str, self.rest.shape))}] "
                f"(the rest hairstyle's shape), got {x.shape}"
            )
        final = self.rollout(x, strokes)
        voxels = [
            voxelize_strands(p, self.grid, num_points=self.config.voxel_points, seed=self.config.voxel_seed)
            for p in final
        ]
        return HairState.stack(voxels).to_torch(self.device), final

    def _predict(self, states: HairState, motions: Motions, strands: np.ndarray | None) -> HairState:
        return self.predict(states, motions, strands=strands)

    def rollout(self, strands: np.ndarray, strokes: Sequence[Stroke]) -> np.ndarray:
        """Simulate strands [B, S, N, 3] (head frame, at rest) through one stroke each and the settle ->
        final strands [B, S, N, 3] float32 m."""
        from hairbot.sim.solver import HairSolver, SolverState

        cfg, sim = self.config, self.config.sim
        batch = len(strokes)
        solver = HairSolver(
            np.repeat(self.rest[None], batch, axis=0),
            sim,
            twist_gap=self.twist_gap,
            head=self.head,
            device=cfg.warp_device,
        )
        moved = np.linalg.norm(strands[:, :, 1:] - self.rest[None, :, 1:], axis=-1).max(-1) > sim.gravity_threshold
        gravity = {"always": np.ones_like(moved), "off": np.zeros_like(moved)}.get(sim.gravity_mode, moved)
        now = solver.get_state()
        solver.set_state(
            SolverState(
                positions=strands.copy(),
                velocities=np.zeros_like(strands),
                gravity_on=gravity.astype(np.int32),
                resting=np.zeros(moved.shape, np.int32),
                head_pose=now.head_pose,
                tool=now.tool,
                steps=0,
            )
        )
        # Per-step tool tracks [B, T, 3], padded with each stroke's last pose; active while the stroke runs.
        runs = [max(1, math.ceil(s.duration_s / sim.dt - 1e-9)) for s in strokes]
        settle = math.ceil(cfg.settle_s / sim.dt - 1e-9)
        total = max(runs) + settle
        t = np.arange(1, max(runs) + 1) * sim.dt
        track = [s.at(np.minimum(t, s.duration_s)) for s in strokes]
        tips = np.stack([a for a, _ in track])
        axes = np.stack([b for _, b in track])
        runs = np.array(runs)
        solver.set_tool(np.stack([s.tips[0] for s in strokes]), np.stack([s.axes[0] for s in strokes]), teleport=True)
        for k in range(total):
            j = min(k, tips.shape[1] - 1)
            solver.set_paused(k >= runs + settle)
            solver.set_tool(tips[:, j], axes[:, j], active=k < runs)
            solver.step()
        solver.check_finite()
        self.last_steps = total
        return solver.positions("head")
