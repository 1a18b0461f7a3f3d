"""The `physical` preset against Euler-Bernoulli: a clamped cantilever's static sag at the preset's own step,
independent of the Newton iterations and substeps."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.sim import HairSolver, SimConfig
from hairbot.sim.physical.reference import cantilever_sag
from tests.sim.physical_helpers import cantilevers, free_physical, rod_material

VERTICES = 22  # 20 free segments of 1 cm after the clamped one
SEGMENT = 0.01


def static_sag(youngs_modulus: float, **config) -> float:
    """Tip sag, m, of the strand settled under gravity (bending damping 20 ms settles it in 1.5 s)."""
    material = rod_material(youngs_modulus, bend_damping=0.02)
    solver = HairSolver(cantilevers(1, VERTICES, SEGMENT), free_physical(**config), device="cpu", material=material)
    for _ in range(int(round(1.5 / solver.config.dt))):
        solver.step()
    x = solver.positions()[0, 0]
    return float(x[0, 2] - x[-1, 2])


@pytest.mark.parametrize("youngs_modulus", [1e10, 2e9])
def test_cantilever_sag_matches_euler_bernoulli_at_the_preset_step(youngs_modulus):
    assert SimConfig.preset("physical").dt == 0.01
    expected = cantilever_sag(rod_material(youngs_modulus), (VERTICES - 2) * SEGMENT, 9.81)
    sag = static_sag(youngs_modulus)
    assert abs(sag / expected - 1.0) < 0.02, f"sag {sag * 1e3:.4f} mm vs Euler-Bernoulli {expected * 1e3:.4f} mm"


def test_sag_does_not_depend_on_iterations_or_substeps():
    base = static_sag(2e9)
    more_iterations = static_sag(2e9, direct_iterations=16, direct_tolerance=1e-9)
    more_substeps = static_sag(2e9, substeps=20)
    for name, sag in (("4x iterations", more_iterations), ("4x substeps", more_substeps)):
        assert abs(sag / base - 1.0) < 0.02, f"{name}: sag {sag * 1e3:.4f} mm vs {base * 1e3:.4f} mm"


def test_direct_solve_ends_under_its_tolerance():
    cfg = free_physical()
    solver = HairSolver(cantilevers(3, 12), cfg, device="cpu", material=rod_material(1e9, bend_damping=0.02))
    for _ in range(60):
        solver.step()
    residual = solver.rods.residuals()
    assert np.all(residual < cfg.direct_tolerance), f"residuals {residual} vs tolerance {cfg.direct_tolerance}"
    assert np.all(solver.rods.iterations_used() < cfg.direct_iterations)
