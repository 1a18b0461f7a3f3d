"""Settle a hairstyle under gravity: the equilibrium the neat procedural shape sags to, no comb touching it.

The procedural hairstyles are neat rest shapes (rest lengths, bend and twist angles), not equilibria under
gravity: left alone with gravity on, a strand sags from them. `settle_hair` runs a one-world `HairSolver`
with `gravity_mode="always"` and the comb inactive until every particle is slower than `max_speed_m_s`
(after at least `min_s`) or `max_s` has passed, optionally damped more than the config damps (the equilibrium
does not depend on it, only how soon the hair reaches it), and returns the settled strands with the solver
state they stopped in (`SettledHair`; `settle_strands`: the strands only). With gravity always on, a strand
disturbed from the settled hair returns toward it, so the settled hair is a goal combing can reach and a
start from which only what the comb touches moves; the solver keeps the procedural shape as its rest shape.

Users: the closed-loop episode's goal (`hairbot.planning.episode`) and the dataset generator's start state
with gravity "always" (`hairbot.data.simulate`). Positions in m, head frame; times in simulated s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hairbot.sim.config import SimConfig
from hairbot.sim.solver import HairSolver, SolverState

__all__ = ["SETTLE_DAMPING", "SETTLE_S", "SETTLE_SPEED_M_S", "SettledHair", "settle_hair", "settle_strands"]

SETTLE_S = 3.0
"""Longest settle, simulated s."""
SETTLE_SPEED_M_S = 1e-3
"""The hair counts as settled once every particle is slower than this, m/s."""
SETTLE_DAMPING = 0.99
"""Fraction of its velocity a particle keeps per substep while settling hair whose config damps less (the
`physical` preset keeps all of it, 1.0: long strands then swing for over 10 s; at the paper's 0.99 they
come to rest in about 3 s), for `settle_hair(damping=...)`."""


@dataclass(frozen=True)
class SettledHair:
    """A hairstyle settled under gravity (`settle_hair`): the strands and the one-world solver state they
    came to rest in, to start other solvers of the same rest shape and `SimConfig` from (`state_for`)."""

    positions: np.ndarray
    """[S, N, 3] float32 m, head frame: the settled strands."""
    state: SolverState
    """The settle solver's state when it stopped: one world, its head at the identity pose (solver frame =
    head frame)."""
    seconds: float
    """Simulated time the settle ran, s (at most its max_s: it stops once the hair is still)."""

    def state_for(self, worlds: int) -> SolverState:
        """The settled state in each of `worlds` worlds, at step 0, for `HairSolver.set_state` of a solver
        made with this hairstyle's rest shape in every world, the same `SimConfig` and identity head poses.
        Velocities are kept: each world goes on exactly as the settle would have."""

        def tile(a: np.ndarray) -> np.ndarray:  # [1, ...] -> [worlds, ...]
            return np.repeat(a, worlds, axis=0)

        rods = None
        if self.state.rods is not None:  # [S, N, ...] per strand of the one world -> [worlds * S, N, ...]
            rods = {k: np.tile(v, (worlds,) + (1,) * (v.ndim - 1)) for k, v in self.state.rods.items()}
        s = self.state
        return dataclasses.replace(
            s,
            positions=tile(s.positions),
            velocities=tile(s.velocities),
            gravity_on=tile(s.gravity_on),
            resting=tile(s.resting),
            head_pose=tile(s.head_pose),
            tool=tile(s.tool),
            steps=0,
            rods=rods,
        )


def settle_hair(
    rest_positions: np.ndarray,
    config: SimConfig | None = None,
    *,
    twist_gap: int | None = None,
    device: str = "cpu",
    max_s: float = SETTLE_S,
    min_s: float = 0.5,
    max_speed_m_s: float = SETTLE_SPEED_M_S,
    damping: float | None = None,
) -> SettledHair:
    """The hairstyle rest_positions [S, N, 3] m, head frame (its rest shape), settled under gravity
    ("always", whatever `config`'s mode; None: the "cpu-small" preset), no comb; roots stay where they are.
    Stops after max_s simulated s, or once every particle is slower than max_speed_m_s m/s (checked every
    0.05 s from min_s s on). damping: the fraction of its velocity a particle keeps per substep while
    settling (None: the config's; e.g. `SETTLE_DAMPING`)."""
    rest = np.asarray(rest_positions, dtype=np.float32)
    sim = (config or SimConfig.preset("cpu-small")).replace(gravity_mode="always")
    if damping is not None:
        sim = sim.replace(damping=damping)
    solver = HairSolver(rest, sim, twist_gap=twist_gap, device=device)
    steps = max(1, math.ceil(max_s / sim.dt - 1e-9))
    at_least = math.ceil(min_s / sim.dt - 1e-9)
    check = max(1, round(0.05 / sim.dt))
    for k in range(1, steps + 1):
        solver.step()
        if k >= at_least and k % check == 0:
            if float(solver.particle_speeds().max()) < max_speed_m_s:
                break
    solver.check_finite()
    return SettledHair(
        positions=solver.positions("head")[0].astype(np.float32),
        state=solver.get_state(),
        seconds=solver.steps * sim.dt,
    )


def settle_strands(
    rest_positions: np.ndarray,
    config: SimConfig | None = None,
    *,
    twist_gap: int | None = None,
    device: str = "cpu",
    max_s: float = SETTLE_S,
    min_s: float = 0.5,
    max_speed_m_s: float = SETTLE_SPEED_M_S,
    damping: float | None = None,
) -> np.ndarray:
    """Settled strands [S, N, 3] float32 m, head frame, of the hairstyle rest_positions [S, N, 3] (its rest
    shape) under gravity ("always", whatever `config`'s mode), no comb; roots stay where they are
    (`settle_hair`'s positions)."""
    return settle_hair(
        rest_positions,
        config,
        twist_gap=twist_gap,
        device=device,
        max_s=max_s,
        min_s=min_s,
        max_speed_m_s=max_speed_m_s,
        damping=damping,
    ).positions
