"""The `physical` preset in motion: a released cantilever's tip against a converged reference, energy at zero
damping, batched worlds against one alone, CPU determinism, precision far from the origin."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from hairbot.sim import HairSolver
from hairbot.sim.physical.energy import strand_energy
from hairbot.sim.physical.reference import planar_cantilever
from tests.sim.physical_helpers import cantilevers, free_physical, rod_material, tip_path

STRANDS, VERTICES, SEGMENT = 50, 21, 0.01  # the case: 1 cm segments, r 1 mm, E 1e8 Pa, rho 1300
DURATION = 1.0 / 6.0  # 100 steps of 1/600 s

ENERGY_DRIFT = 0.03
"""Stated bound on the energy the undamped solve loses over 100 steps of 1/600 s (5 substeps), as a fraction
of the largest kinetic energy on the way (measured 1.7 %: the backward-Euler-like position update damps the
stretch-shear modes the release excites)."""


@functools.cache
def reference(dt: float) -> np.ndarray:
    times = dt * np.arange(1, int(round(DURATION / dt)) + 1)
    return planar_cantilever(rod_material(), VERTICES, SEGMENT, -9.81, times)  # [T, 2] along, up


@pytest.mark.parametrize("dt, tolerance", [(1.0 / 600.0, 0.02), (1.0 / 120.0, 0.05)])
def test_tip_trajectory_of_50_cantilevers_matches_a_converged_reference(dt, tolerance):
    hair = cantilevers(STRANDS, VERTICES, SEGMENT)
    solver = HairSolver(hair, free_physical(dt=dt), device="cpu", material=rod_material())
    path = tip_path(solver, int(round(DURATION / dt)))  # [T, S, 3]
    direction = (hair[:, -1] - hair[:, 0]) / np.linalg.norm(hair[:, -1] - hair[:, 0], axis=-1, keepdims=True)
    along = np.einsum("tsj,sj->ts", path, direction)
    ref = reference(dt)
    error = np.hypot(along - ref[:, None, 0], path[..., 2] - ref[:, None, 1])  # [T, S] m
    excursion = np.linalg.norm(ref - [(VERTICES - 1) * SEGMENT, 0.0], axis=1).max()
    worst = error.max() / excursion
    assert worst < tolerance, f"tip error {worst:.2%} of its {excursion * 1e3:.1f} mm excursion at dt {dt:.5f}"


def test_undamped_energy_drifts_less_than_stated():
    solver = HairSolver(
        cantilevers(1, VERTICES, SEGMENT), free_physical(dt=1.0 / 600.0), device="cpu", material=rod_material()
    )
    start = strand_energy(solver)["total"][0, 0]
    totals, kinetic = [], []
    for _ in range(100):
        solver.step()
        e = strand_energy(solver)
        totals.append(e["total"][0, 0])
        kinetic.append(e["kinetic"][0, 0])
    drift = np.abs(np.array(totals) - start).max() / max(kinetic)
    assert drift < ENERGY_DRIFT, f"energy drift {drift:.2%} of the peak kinetic energy"


def test_batched_worlds_match_one_alone_and_runs_repeat_to_the_bit():
    hair = cantilevers(4, 12)
    materials = [rod_material(e) for e in (1e8, 3e8, 1e9, 2e8)]
    other = cantilevers(4, 12)[:, ::-1] * [1.0, 1.0, 1.0]  # a second world with different (reversed) hair
    other = other - other[:, :1] + hair[:, :1]
    cfg = free_physical(dt=1.0 / 300.0)

    def run(rest, mats):
        solver = HairSolver(rest, cfg, device="cpu", material=mats)
        for _ in range(30):
            solver.step()
        return solver.positions()

    alone = run(hair, materials)
    batched = run(np.stack([hair, other]), materials)
    np.testing.assert_array_equal(batched[0], alone[0])
    np.testing.assert_array_equal(run(hair, materials), alone)


def test_a_strand_far_from_the_origin_moves_as_one_at_the_origin():
    near = cantilevers(2, 12)
    far = near + [3.0, -2.0, 0.0]  # 3.6 m from the head (the divergence check's limit is 5 m)
    cfg = free_physical(dt=1.0 / 300.0)
    material = rod_material(1e8, bend_damping=0.01)
    paths = []
    for rest in (near, far):
        solver = HairSolver(rest, cfg, device="cpu", material=material)
        path = []
        for _ in range(40):
            solver.step()
            path.append(solver.rods.positions_solver() - rest[:, :1])  # float64 from the root-relative state
        paths.append(np.array(path))
    # The far rest shape differs from the near one by float64 rounding (1e-16 m), which may flip the float32
    # rounding of its rest data; beyond that the root-relative state moves as it does at the origin.
    np.testing.assert_allclose(paths[1], paths[0], rtol=0, atol=5e-7)
    assert np.abs(paths[0][-1] - paths[0][0]).max() > 1e-3
