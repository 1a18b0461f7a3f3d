"""Hair at rest under gravity, and the load a hanging strand puts on the comb: what the follow-the-leader
sweep's velocity correction (`SimConfig.ftl_velocity_correction`) changes."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.hair.styles import make_hairstyle
from hairbot.sim import HairSolver, SimConfig

DRAPED = [79, 122, 86, 51]
"""Strands of the cpu-small bob_fringe that lie on the scalp and kept swinging without the correction."""


def draped_speed(correction: float) -> float:
    """Fastest particle, m/s, of DRAPED after 3 s under gravity with no comb."""
    hair = make_hairstyle("bob_fringe", num_strands=200, num_vertices=32, seed=0)
    cfg = SimConfig.preset("cpu-small").replace(
        gravity_mode="always", inter_strand_contacts=False, ftl_velocity_correction=correction
    )
    solver = HairSolver(hair.positions[DRAPED], cfg, twist_gap=hair.twist_gap, device="cpu")
    for _ in range(300):
        solver.step()
    return float(solver.particle_speeds().max())


def test_strands_draped_on_the_head_come_to_rest_under_gravity():
    assert draped_speed(1.0) < 5e-3
    assert draped_speed(0.0) > 2e-2, "the plain sweep keeps them moving (the defect the correction removes)"


def comb_load(correction: float) -> tuple[np.ndarray, float]:
    """A limp strand from a clamped horizontal root over a frictionless comb, hanging 20 cm beyond it: the
    mean force on the comb over the last second (N, world) and the hanging part's weight (N)."""
    cfg = SimConfig.preset("cpu-small").replace(
        gravity_mode="always",
        inter_strand_contacts=False,
        bending_compliance=1.0,
        twist_compliance=1.0,
        tool_friction=0.0,
        ftl_velocity_correction=correction,
    )
    ds, corner = 0.005, np.array([0.45, 0.0, 0.15])  # far from the head
    flat = [corner + [-0.1 + k * ds, 0.0, 0.0] for k in range(20)]
    hanging = [corner + [0.0, 0.0, -k * ds] for k in range(41)]
    solver = HairSolver(np.array(flat + hanging, np.float32)[None], cfg, twist_gap=4, device="cpu")
    tip = corner + [0.0, -0.03, -(cfg.tool_radius + cfg.particle_radius)]  # comb axis along +y under the corner
    axis = np.array([0.0, 1.0, 0.0])
    solver.set_tool(tip, axis, active=True, teleport=True)
    forces = []
    for _ in range(300):
        solver.set_tool(tip, axis, active=True)
        solver.step()
        forces.append(solver.tool_force()[0])
    x = solver.positions()[0, 0]
    weight = cfg.force_linear_density * ds * float((x[:, 2] < tip[2]).sum()) * abs(cfg.gravity[2])
    return np.mean(forces[-100:], axis=0), weight


@pytest.mark.parametrize("correction", [1.0, 0.0])
def test_the_comb_carries_part_of_a_hanging_strands_weight_only_with_the_correction(correction):
    force, weight = comb_load(correction)
    if correction == 0.0:
        # The plain sweep moves only each segment's child: the hanging part's pull never reaches the vertex
        # on the comb.
        assert np.linalg.norm(force) < 0.05 * weight, (force, weight)
        return
    # Frictionless and at rest, the comb would carry (-W, 0, -W): the weight and the tension towards the
    # root. The iterated solve carries a part of it down and back along the strand.
    assert force[0] < 0 and force[2] < 0, force
    assert np.linalg.norm(force) > 0.25 * weight, (force, weight)
