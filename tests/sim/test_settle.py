"""Hair settled under gravity (`hairbot.sim.settle`): an equilibrium of the solver with the procedural rest
shape, and a state other solvers of that shape start from and go on exactly as the settle would have."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.hair.styles import make_hairstyle
from hairbot.sim import HairSolver, SimConfig, settle_hair, settle_strands
from hairbot.sim.settle import SETTLE_DAMPING


@pytest.fixture(scope="module", params=["cpu-small", "physical"])
def settled(request):
    """bob_fringe 12 x 8 settled for at most 2 s with the preset's physics (gravity "always"), damped as
    the dataset generator settles it (`SETTLE_DAMPING`: the physical preset's own damping is none)."""
    hair = make_hairstyle("bob_fringe", num_strands=12, num_vertices=8, seed=0)
    sim = SimConfig.preset(request.param)
    settled = settle_hair(hair.positions, sim, twist_gap=hair.twist_gap, max_s=2.0, min_s=0.2, damping=SETTLE_DAMPING)
    return hair, sim, settled


def test_the_settle_sags_the_free_vertices_and_keeps_the_roots(settled):
    hair, sim, out = settled
    assert out.positions.shape == hair.positions.shape and out.positions.dtype == np.float32
    assert 0.2 <= out.seconds <= 2.0 + 1e-9
    np.testing.assert_array_equal(out.positions[:, :2], hair.positions[:, :2])  # roots and clamped segments
    assert np.linalg.norm(out.positions - hair.positions, axis=-1).max() > 0.002  # gravity moved the hair
    again = settle_strands(hair.positions, sim, twist_gap=hair.twist_gap, max_s=2.0, min_s=0.2, damping=SETTLE_DAMPING)
    np.testing.assert_array_equal(again, out.positions)  # the strands-only form, deterministic on the CPU


def test_worlds_started_from_the_settled_state_go_on_as_the_settle_did(settled):
    """Three worlds of the procedural rest shape set to `state_for(3)`: the settled strands in each, and
    0.2 s on, each equals one world that settled and then ran 0.2 s more, bit for bit."""
    hair, sim, out = settled
    rest = hair.positions.astype(np.float32)
    batched = HairSolver(np.repeat(rest[None], 3, axis=0), sim.replace(gravity_mode="always"), twist_gap=hair.twist_gap)
    batched.set_state(out.state_for(3))
    assert batched.steps == 0
    np.testing.assert_array_equal(batched.positions(), np.repeat(out.positions[None], 3, axis=0))
    np.testing.assert_allclose(batched.rest_positions()[0], rest, atol=1e-6)  # the rest shape stays procedural
    alone = HairSolver(rest, sim.replace(gravity_mode="always"), twist_gap=hair.twist_gap)
    alone.set_state(out.state)
    steps = round(0.2 / sim.dt)
    for _ in range(steps):
        batched.step()
        alone.step()
    x = batched.positions()
    for w in range(3):
        np.testing.assert_array_equal(x[w], alone.positions()[0])
    sag = np.linalg.norm(out.positions - rest, axis=-1).max()
    assert np.linalg.norm(x[0] - out.positions, axis=-1).max() < 0.2 * sag  # near equilibrium: little moves on
