"""The Warp strand simulator: the paper's XPBD strands (stretch, bending and twist constraints) or, with the
`physical` preset, Cosserat rods with SI `Material`s solved directly per strand; head/comb/inter-strand
contacts with friction, gravity scheduling, batched worlds; hair settled under gravity (`settle`)."""

from hairbot.sim.config import PRESET_SIZES, PRESETS, SimConfig
from hairbot.sim.material import Material
from hairbot.sim.options import SolverOptions
from hairbot.sim.settle import SETTLE_S, SettledHair, settle_hair, settle_strands
from hairbot.sim.solver import HairInputError, HairSolver, SolverState, scaled_twist_gap

__all__ = [
    "PRESETS",
    "PRESET_SIZES",
    "SETTLE_S",
    "HairInputError",
    "HairSolver",
    "Material",
    "SettledHair",
    "SimConfig",
    "SolverOptions",
    "SolverState",
    "scaled_twist_gap",
    "settle_hair",
    "settle_strands",
]
