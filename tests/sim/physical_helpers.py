"""Strands and runs the `physical` preset's tests share: horizontal cantilevers away from the head."""

from __future__ import annotations

import numpy as np

from hairbot.sim import HairSolver, Material, SimConfig
from hairbot.sim.physical.reference import horizontal_cantilever

ORIGIN = (0.0, 0.0, 0.6)
"""Root of the test strands, m: above the mannequin (its contacts are off anyway)."""


def rod_material(youngs_modulus: float = 1e8, **changes) -> Material:
    """The issue's test strand: r 1 mm, rho 1300 kg/m^3, Poisson ratio 0.5."""
    return Material(youngs_modulus=youngs_modulus, poisson_ratio=0.5, radius=1e-3, density=1300.0, **changes)


def free_physical(**changes) -> SimConfig:
    """The physical preset without head or inter-strand contacts."""
    return SimConfig.preset("physical").replace(inter_strand_contacts=False, head_contacts=False, **changes)


def cantilevers(strands: int, vertices: int, segment: float = 0.01) -> np.ndarray:
    """[strands, vertices, 3]: horizontal strands from ORIGIN in directions spread around z."""
    angles = 2.0 * np.pi * np.arange(strands) / strands
    return np.stack([horizontal_cantilever(vertices, segment, (np.cos(a), np.sin(a), 0.0), ORIGIN) for a in angles])


def tip_path(solver: HairSolver, steps: int) -> np.ndarray:
    """[steps, S, 3] m: every strand's tip relative to its root after each step."""
    out = []
    for _ in range(steps):
        solver.step()
        x = solver.positions()[0]
        out.append(x[:, -1] - x[:, 0])
    return np.array(out)
