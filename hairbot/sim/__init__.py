"""The Warp strand simulator: the paper's XPBD strands (stretch, bending and twist constraints) or, with the
`physical` preset, Cosserat rods with SI `Material`s solved directly per strand; head/comb/inter-strand
contacts with friction, gravity scheduling, batched worlds."""

from hairbot.sim.config import PRESET_SIZES, PRESETS, SimConfig
from hairbot.sim.material import Material
from hairbot.sim.options import SolverOptions
from hairbot.sim.solver import HairInputError, HairSolver, SolverState, scaled_twist_gap

__all__ = [
    "PRESETS",
    "PRESET_SIZES",
    "HairInputError",
    "HairSolver",
    "Material",
    "SimConfig",
    "SolverOptions",
    "SolverState",
    "scaled_twist_gap",
]
