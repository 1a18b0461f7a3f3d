"""The Warp XPBD strand simulator: stretch, bending and twist constraints, head/comb/inter-strand contacts
with friction, gravity scheduling, batched worlds."""

from hairbot.sim.config import PRESET_SIZES, PRESETS, SimConfig
from hairbot.sim.options import SolverOptions
from hairbot.sim.solver import HairInputError, HairSolver, SolverState, scaled_twist_gap

__all__ = [
    "PRESETS",
    "PRESET_SIZES",
    "HairInputError",
    "HairSolver",
    "SimConfig",
    "SolverOptions",
    "SolverState",
    "scaled_twist_gap",
]
