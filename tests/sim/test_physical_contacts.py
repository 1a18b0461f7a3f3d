"""The `physical` preset's head and comb contacts: the load a strand draped over the comb puts on it (against
the weight of its hanging part), and a comb stroke that must not stretch the strands it pushes."""

from __future__ import annotations

import numpy as np

from hairbot.sim import HairSolver, Material, SimConfig, checks
from tests.sim.helpers import spiky_hair

SEGMENT = 0.005
"""m, the draped strand's segment."""


def draped_comb_load(steps: int = 100) -> tuple[np.ndarray, float, float]:
    """A limp strand (E 1 MPa, r 0.2 mm: it bends over about 1 cm) clamped horizontally, running 3 cm to a
    frictionless comb, around it and 15 cm down, at rest in that shape. -> (mean force on the comb over the
    last half second, N, world; weight of the part below the comb's axis, N; largest stretch of any step)."""
    cfg = SimConfig.preset("physical").replace(inter_strand_contacts=False, head_contacts=False, tool_friction=0.0)
    rod = Material(youngs_modulus=1e6, poisson_ratio=0.5, radius=2e-4, density=1300.0, bend_damping=0.02)
    reach = cfg.tool_radius + cfg.particle_radius
    root = np.array([0.45, 0.0, 0.3])  # far from the head
    centre = root + [0.03, 0.0, -reach]  # the comb's axis runs along y under the strand
    arc = [centre + reach * np.array([np.sin(a), 0.0, np.cos(a)]) for a in np.linspace(0, np.pi / 2, 4)[1:]]
    strand = np.array(
        [root + [k * SEGMENT, 0.0, 0.0] for k in range(7)]
        + arc
        + [centre + [reach, 0.0, -k * SEGMENT] for k in range(1, 31)]
    )
    solver = HairSolver(strand[None], cfg, device="cpu", material=rod)
    tip, axis = centre + [0.0, -0.03, 0.0], np.array([0.0, 1.0, 0.0])
    solver.set_tool(tip, axis, active=True, teleport=True)
    forces, stretch = [], 0.0
    for _ in range(steps):
        solver.step()
        forces.append(solver.tool_force()[0])
        stretch = max(stretch, checks.max_stretch(solver.positions()[0], strand[None]))
    x = solver.positions()[0, 0]
    weight = rod.linear_density * SEGMENT * float((x[:, 2] < centre[2]).sum()) * 9.81
    return np.mean(forces[-50:], axis=0), weight, stretch


def test_a_strand_draped_over_the_comb_loads_it_with_its_hanging_weight():
    force, weight, stretch = draped_comb_load()
    # Frictionless and at rest, the comb carries the hanging part's weight W (down) and the tension W towards
    # the root (-x), and the short span's weight near it: about (-W, 0, -1.1 W).
    assert abs(-force[0] / weight - 1.0) < 0.05, (force, weight)
    assert 1.0 < -force[2] / weight < 1.2, (force, weight)
    assert abs(force[1]) < 1e-3 * weight
    assert stretch < 5e-3, stretch  # the material's own strain under that tension: about 2e-3


def test_a_comb_stroke_through_physical_strands_keeps_them_unstretched():
    hair = spiky_hair(16, 10, 0.08)
    cfg = SimConfig.preset("physical").replace(inter_strand_contacts=False)
    solver = HairSolver(hair, cfg, device="cpu")
    rest = solver.positions()[0]
    top = rest[rest[..., 2] > np.quantile(rest[..., 2], 0.7)]
    centre, axis = top.mean(axis=0), np.array([1.0, 0.0, 0.0])
    stretch, peak, steps = 0.0, 0.0, 20
    for k in range(steps + 1):  # 20 cm front to back in 0.2 s through the upper hair
        solver.set_tool(centre - 0.08 * axis + [0.0, 0.1 - 0.2 * k / steps, 0.0], axis, teleport=k == 0)
        if k:
            solver.step()
            stretch = max(stretch, checks.max_stretch(solver.positions()[0], rest))
            peak = max(peak, float(np.linalg.norm(solver.tool_force()[0])))
    assert np.linalg.norm(solver.positions()[0] - rest, axis=-1).max() > 0.02, "the comb should move the hair"
    assert peak > 1e-3, peak
    # Before contacts were held in a second pass of the solve, the comb's particle shifts left 5 % here.
    assert stretch < 1e-2, stretch
