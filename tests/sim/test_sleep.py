"""Resting strands: coming to rest, sleeping exactly still, waking when pushed, following the head."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hairbot.sim import HairSolver, SimConfig, checks
from tests.sim.helpers import (
    comb_sweep,
    config,
    run,
    scheduled,
    spiky_hair,
)


def test_resting_hair_stays_put_when_the_head_sits_far_from_the_world_origin():
    # float32 rounding of world coordinates half a metre out used to make resting hair creep (~0.1 mm/s);
    # the solver works in a frame re-centred on the head.
    hair = spiky_hair(strands=30, vertices=12)
    T = np.eye(4)
    T[:3, 3] = [0.45, 0.0, 0.30]
    solver = HairSolver(hair, SimConfig.preset("cpu-small"), device="cpu", T_world_head=T)
    for _ in range(150):
        solver.set_head_pose(T)
        solver.step()
    assert np.abs(solver.positions("head")[0] - hair).max() < 5e-5
    np.testing.assert_allclose(solver.positions("world")[0], hair + T[:3, 3], atol=1e-6)


def test_slow_strands_without_gravity_come_to_rest_and_falling_ones_do_not():
    hair = spiky_hair(strands=20, vertices=12)
    nudge = np.zeros_like(hair)
    nudge[:, 2:] = [0.0, 4e-4, 0.0]  # 0.4 mm/s: a neighbour's push, well under rest_speed
    speeds = {}
    for rest_speed in (SimConfig().rest_speed, 0.0):
        cfg = SimConfig.preset("cpu-small").replace(
            gravity_mode="off", rest_speed=rest_speed, inter_strand_contacts=False
        )
        solver = HairSolver(hair, cfg, device="cpu")
        solver.set_state(dataclasses.replace(solver.get_state(), velocities=nudge[None]))
        moved = np.abs(run(solver, 3) - hair).max()
        speeds[rest_speed] = np.abs(solver.get_state().velocities).max()
        if rest_speed > 0.0:
            assert moved < 1e-6  # stopped within the first substep (0.4 mm/s x 2 ms = 0.8 um)
    assert speeds[SimConfig().rest_speed] == 0.0
    assert speeds[0.0] > 1e-4  # without it the push carries on, damped only by the bending and damping

    # gravity on: a strand starting from rest must fall although it starts slower than rest_speed
    falling = HairSolver(hair, config(), device="cpu")
    assert np.abs(run(falling, 5) - hair).max() > 1e-4


def test_resting_hair_sleeps_and_stays_exactly_put():
    hair = spiky_hair()
    solver = HairSolver(hair, scheduled(), device="cpu")
    first = run(solver, 1)
    assert solver.get_state().resting.all()  # every strand was solved once, then stopped
    assert np.array_equal(run(solver, 5), first)  # asleep: not even rounding moves it
    awake = run(HairSolver(hair, scheduled(sleep_at_rest=False), device="cpu"), 6)
    assert np.abs(awake - first).max() < 1e-6  # what sleeping gives up: the drift of a converged solve


def test_sleeping_changes_a_comb_sweep_by_less_than_a_micrometre_of_noise_in_the_hair_does():
    # The comb wakes the strands it may reach (its slack under half a segment); missing one would let the comb
    # pass through it. Contacts are chaotic: 1 um of noise in the initial hair moves the result by up to 0.6 mm.
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    finals, peaks = {}, {}
    for sleep in (False, True):
        solver = HairSolver(hair, scheduled(sleep_at_rest=sleep), device="cpu")
        peaks[sleep] = comb_sweep(solver, hair, 40)
        finals[sleep] = solver.positions()[0]
        if sleep:
            assert 0 < solver.get_state().resting.sum() < 60  # the swept strands woke, the others slept
    assert np.abs(finals[True] - hair).max() > 0.05  # the comb really moved the hair
    gap = np.linalg.norm(finals[True] - finals[False], axis=-1)
    assert gap.max() < 1e-4 and np.quantile(gap, 0.95) < 1e-5, (gap.max(), np.quantile(gap, 0.95))
    assert peaks[True] == pytest.approx(peaks[False], rel=1e-3)


def test_a_moving_strand_wakes_the_sleeping_strand_it_pushes():
    hair = spiky_hair(strands=40, vertices=12)
    solver = HairSolver(hair, scheduled(gravity_mode="off"), device="cpu")
    run(solver, 1)
    roots = hair[:, 0]
    dist = np.linalg.norm(roots[:, None] - roots[None], axis=-1) + np.eye(len(hair))
    a, b = np.unravel_index(np.argmin(dist), dist.shape)
    state = solver.get_state()
    assert state.resting.all()
    push = np.zeros_like(state.velocities)
    push[0, a, 2:] = (hair[b, 2:] - hair[a, 2:]) / dist[a, b] * 0.5  # strand a swings into b at 0.5 m/s
    solver.set_state(dataclasses.replace(state, velocities=push))
    after = run(solver, 6)[0]
    assert np.abs(after[b] - hair[b]).max() > 1e-4  # b was pushed ...
    assert checks.max_stretch(after[b], hair[b]) < 1e-4  # ... and solved (moved without its solve it would stretch)
    assert np.abs(np.delete(after, [a, b], axis=0) - np.delete(hair, [a, b], axis=0)).max() < 1e-3


def test_sleeping_hair_follows_a_moving_head():
    hair = spiky_hair()
    solver = HairSolver(hair, scheduled(), device="cpu")
    run(solver, 1)
    T = np.eye(4)
    for step in range(1, 11):
        T[:3, 3] = [0.001 * step, 0.0, 0.0]
        solver.set_head_pose(T)
        solver.step()
        world = solver.positions("world")[0]
        assert checks.max_stretch(world, hair) < 1e-4, step  # the whole strand moves with its root, at every step
    assert np.abs(world[:, -1, 0] - hair[:, -1, 0]).mean() > 5e-3  # the tips came along, not just the roots
