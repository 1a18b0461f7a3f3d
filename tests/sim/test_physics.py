"""Physics of single strands, away from the head: hanging, cantilever bending, curl retention by twist."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hairbot.sim import HairSolver, SimConfig

ABOVE_HEAD = np.array([0.0, 0.0, 0.6])  # far from the mannequin: no head contact


def free_config(**changes) -> SimConfig:
    return SimConfig.preset("paper").replace(
        **{"gravity_mode": "always", "inter_strand_contacts": False, "check_every": 50, **changes}
    )


def horizontal_strand(n: int, length: float) -> np.ndarray:
    pos = np.zeros((1, n, 3))
    pos[0, :, 0] = np.linspace(0.0, length, n)
    return pos + ABOVE_HEAD


def settle(solver: HairSolver, steps: int) -> np.ndarray:
    for _ in range(steps):
        solver.step()
    return solver.positions()[0]


def test_hanging_strand_settles_to_vertical_line():
    n, length = 16, 0.15
    seg = length / (n - 1)
    # Flexible strand (bending off) whose clamped first segment points down, released horizontally: an
    # inextensible chain hangs straight down from it.
    rest = horizontal_strand(n - 1, length - seg)[:, [0] + list(range(n - 1))]
    rest[0, 1:] -= [0.0, 0.0, seg]
    cfg = free_config(bending_iterations=0, twist_iterations=0, damping=0.97)
    solver = HairSolver(rest, cfg, device="cpu")
    x = settle(solver, 400)[0]
    arc = np.linspace(0.0, length, n)
    expected = ABOVE_HEAD - np.outer(arc, [0.0, 0.0, 1.0])
    err = np.linalg.norm(x - expected, axis=1).max()
    assert err < 0.02 * length, f"max deviation from the vertical line {err:.4f} m"
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    np.testing.assert_allclose(seg, length / (n - 1), rtol=1e-3)


def tip_droop(bending_compliance: float) -> float:
    cfg = free_config(bending_compliance=bending_compliance, twist_iterations=0, damping=0.95)
    solver = HairSolver(horizontal_strand(20, 0.12), cfg, device="cpu")
    x = settle(solver, 150)[0]
    return float(ABOVE_HEAD[2] - x[-1, 2])


def test_bending_stiffness_reduces_cantilever_droop():
    stiff, soft = tip_droop(1e-5), tip_droop(50.0)
    assert soft > 0.05, f"soft strand should droop a lot, drooped {soft:.4f} m"
    assert stiff < 0.5 * soft, f"stiff droop {stiff:.4f} m vs soft {soft:.4f} m"


def helix(n: int, turns: float, radius: float, pitch: float) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi * turns, n)
    pos = np.stack([radius * np.cos(t) - radius, radius * np.sin(t), -pitch * t / (2 * np.pi)], axis=1)
    return pos[None] + ABOVE_HEAD


def test_twist_constraints_preserve_curl_better_than_bending_alone():
    # Consecutive-triplet angles alone do not hold torsion: under gravity a curl unrolls while every local
    # angle is kept. The skip-connected (i-k, i, i+k) constraints hold the helix; it still lengthens under the
    # weight of its lower coils, which the follow-the-leader correction carries up the strand.
    rest = helix(60, turns=4, radius=0.012, pitch=0.03)[0]
    span = lambda x: float(np.linalg.norm(x[-1] - x[0]))  # noqa: E731
    result = {}
    for label, twist_iters in (("bending only", 0), ("bending + twist", 20)):
        cfg = free_config(twist_iterations=twist_iters, damping=0.95)
        solver = HairSolver(rest[None], cfg, twist_gap=5, device="cpu")
        x = settle(solver, 150)[0]
        result[label] = (np.sqrt(((x - rest) ** 2).sum(1).mean()), span(x) / span(rest))
        assert solver.particle_speeds().max() < 0.05, f"{label}: the helix should have come to rest"
    (rms_bend, span_bend), (rms_twist, span_twist) = result["bending only"], result["bending + twist"]
    assert span_bend > 2.0, f"without twist the curl should unroll, span ratio {span_bend:.2f}"
    assert span_twist < 0.75 * span_bend, f"with twist the curl keeps more of its extent, {result}"
    assert rms_twist < 0.6 * rms_bend, result


def tip_velocity_after_a_flick(max_speed: float) -> np.ndarray:
    """A horizontal strand set turning about its root with its tip at 10 m/s (downwards), one step later."""
    rest = horizontal_strand(20, 0.12)
    solver = HairSolver(rest, free_config(gravity_mode="off", max_speed=max_speed, damping=1.0), device="cpu")
    velocities = np.zeros_like(rest)[None]
    velocities[0, 0, :, 2] = -10.0 * (rest[0, :, 0] - rest[0, 0, 0]) / 0.12
    solver.set_state(dataclasses.replace(solver.get_state(), velocities=velocities))
    solver.step()
    v = solver.get_state().velocities[0, 0]
    moved = solver.particle_speeds()[0]
    assert moved.max() == pytest.approx(moved[-1], rel=1e-3), "the tip moved fastest"
    return v[-1]  # the tip's: no follow-the-leader correction (it has no child)


def test_a_strand_flicked_faster_than_max_speed_is_slowed_to_it_and_keeps_turning():
    assert np.linalg.norm(tip_velocity_after_a_flick(0.0)) > 5.0
    tip = tip_velocity_after_a_flick(1.0)
    assert 0.5 < np.linalg.norm(tip) <= 1.0 + 1e-5, tip
    assert tip[2] < -0.5, f"still turning downwards, {tip}"


def test_speed_capped_count_names_the_particles_the_cap_slowed():
    """One substep: exactly the particles of the flicked strand whose uncapped speed exceeds the cap are counted;
    none without a cap, none after a reset."""
    rest = horizontal_strand(20, 0.12)
    counts = {}
    for cap in (0.0, 1.0):
        cfg = free_config(gravity_mode="off", max_speed=cap, damping=1.0, substeps=1)
        solver = HairSolver(rest, cfg, device="cpu")
        velocities = np.zeros_like(rest)[None]
        velocities[0, 0, :, 2] = -10.0 * (rest[0, :, 0] - rest[0, 0, 0]) / 0.12
        solver.set_state(dataclasses.replace(solver.get_state(), velocities=velocities))
        solver.step()
        counts[cap] = int(solver.speed_capped_count()[0])
        if cap == 0.0:
            uncapped = np.linalg.norm(solver.get_state().velocities[0, 0], axis=-1)
        else:
            solver.reset_speed_capped()
            assert solver.speed_capped_count().tolist() == [0]
    assert counts[0.0] == 0
    assert counts[1.0] == int((uncapped > 1.0).sum()) > 5, (counts, uncapped)
