"""Settle a hairstyle under gravity: the equilibrium the neat procedural shape sags to, no comb touching it.

The procedural hairstyles are neat rest shapes (rest lengths, bend and twist angles), not equilibria under the
paper's gravity ((0, 0, -5) m/s^2): left alone with gravity on, a strand sags from them. `settle_strands` runs
a `HairSolver` with `gravity_mode="always"` and the comb inactive until every particle is slower than
`max_speed_m_s` (after at least `min_s`) or `max_s` has passed, and returns the settled strands. With gravity
always on, a strand disturbed from the settled hair returns toward it, so the settled hair is a goal combing
can reach; the solver keeps the procedural shape as its rest shape.
"""

from __future__ import annotations

import math

import numpy as np

from hairbot.sim.config import SimConfig

SETTLE_S = 3.0
"""Longest settle, simulated s."""
SETTLE_SPEED_M_S = 1e-3
"""The hair counts as settled once every particle is slower than this, m/s."""


def settle_strands(
    rest_positions: np.ndarray,
    config: SimConfig | None = None,
    *,
    twist_gap: int | None = None,
    device: str = "cpu",
    max_s: float = SETTLE_S,
    min_s: float = 0.5,
    max_speed_m_s: float = SETTLE_SPEED_M_S,
) -> np.ndarray:
    """Settled strands [S, N, 3] float32 m, head frame, of the hairstyle rest_positions [S, N, 3] (its rest
    shape) under gravity ("always", whatever `config`'s mode), no comb; roots stay where they are."""
    from hairbot.sim.solver import HairSolver

    rest = np.asarray(rest_positions, dtype=np.float32)
    sim = (config or SimConfig.preset("cpu-small")).replace(gravity_mode="always")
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
    return solver.positions("head")[0].astype(np.float32)
