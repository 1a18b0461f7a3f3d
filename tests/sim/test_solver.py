"""Solver mechanics: input validation, divergence detection, determinism, batching, paused worlds, the moving
head, the comb near the roots, options, CPU/CUDA agreement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp

from hairbot.errors import ConfigError, SimulationDiverged
from hairbot.sim import HairInputError, HairSolver, SimConfig, SolverOptions, checks
from tests.sim.helpers import (
    comb_sweep,
    config,
    run,
    scheduled,
    spiky_hair,
    straight_strand_above_the_head,
)


def test_rejects_bad_input_with_clear_errors():
    hair = spiky_hair()
    nan_root = hair.copy()
    nan_root[3, 0, 1] = np.nan
    with pytest.raises(HairInputError, match="strand 3 has a non-finite root"):
        HairSolver(nan_root, config(), device="cpu")
    zero_seg = hair.copy()
    zero_seg[5, 4] = zero_seg[5, 3]
    with pytest.raises(HairInputError, match="strand 5 segment 3 has zero length"):
        HairSolver(zero_seg, config(), device="cpu")
    with pytest.raises(HairInputError, match=r"\[S, N, 3\] or \[B, S, N, 3\]"):
        HairSolver(hair[..., :2], config(), device="cpu")
    with pytest.raises(HairInputError, match="one twist gap or 2"):
        HairSolver(np.stack([hair, hair]), config(), twist_gap=[10, 12, 14], device="cpu")
    with pytest.raises(ConfigError, match=r"SolverOptions.solve_registers: expected None or in 32\.\.255, got 8"):
        HairSolver(hair, config(), device="cpu", options=SolverOptions(solve_registers=8))
    solver = HairSolver(hair, config(), device="cpu")
    with pytest.raises(HairInputError, match="non-finite"):
        solver.set_tool([0.0, np.inf, 0.0], [0.0, 0.0, 1.0])
    with pytest.raises(HairInputError, match="zero length"):
        solver.set_tool([0.0, 0.0, 0.2], [0.0, 0.0, 0.0])
    with pytest.raises(HairInputError, match="not orthonormal"):
        solver.set_head_pose(np.diag([2.0, 1.0, 1.0, 1.0]))


def test_divergence_raises_naming_world_and_step():
    hair = spiky_hair()
    solver = HairSolver(np.stack([hair, hair, hair]), config(check_every=2), device="cpu")
    run(solver, 1)
    state = solver.get_state()
    velocities = state.velocities.copy()
    velocities[2, 7, 5] = np.nan
    solver.set_state(dataclasses.replace(state, velocities=velocities))
    with pytest.raises(SimulationDiverged, match="world 2 at step 2"):
        run(solver, 1)


def test_same_input_gives_bit_identical_positions_on_cpu():
    hair = spiky_hair()
    a = run(HairSolver(hair, config(), device="cpu"), 15)
    b = run(HairSolver(hair, config(), device="cpu"), 15)
    assert np.array_equal(a, b)
    assert np.abs(a - hair).max() > 1e-3, "gravity should have moved the strands"


def test_world_of_a_batch_matches_it_simulated_alone():
    worlds = [spiky_hair(seed=s) for s in range(3)]
    tips = np.array([[0.03, 0.0, 0.13], [-0.04, 0.02, 0.13], [0.0, -0.05, 0.12]])
    axis = np.array([0.0, 0.0, 1.0])
    batch = HairSolver(np.stack(worlds), config(), twist_gap=[10, 20, 30], device="cpu")
    batch.set_tool(tips, axis, teleport=True)
    alone = HairSolver(worlds[1], config(), twist_gap=20, device="cpu")
    alone.set_tool(tips[1], axis, teleport=True)
    for step in range(12):
        shift = np.array([0.004 * step, 0.0, 0.0])
        batch.set_tool(tips + shift, axis)
        alone.set_tool(tips[1] + shift, axis)
        batch.step()
        alone.step()
    np.testing.assert_allclose(batch.positions()[1], alone.positions()[0], atol=1e-6)
    np.testing.assert_allclose(batch.tool_force()[1], alone.tool_force()[0], rtol=1e-4, atol=1e-6)
    for frame in ("head", "world"):  # some worlds only: the same values, bit for bit
        assert np.array_equal(batch.positions(frame, worlds=[2, 0]), batch.positions(frame)[[2, 0]])
    with pytest.raises(ConfigError, match="worlds must lie in 0..2"):
        batch.positions(worlds=[3])


def test_a_paused_world_stands_still_and_resumes_where_it_stopped():
    """World 1 pauses for 5 steps of a comb sweep (its comb held) while world 0 goes on; resumed, it runs the
    same sweep as world 0, 5 steps late, and ends where world 0 was 5 steps before the end."""
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    solver = HairSolver(np.stack([hair, hair]), scheduled(), device="cpu")
    top = hair[hair[..., 2] > np.quantile(hair[..., 2], 0.7)].mean(axis=0)
    axis = np.array([1.0, 0.0, 0.0])
    steps, pause, delay = 24, range(8, 13), 5
    tips = [top + [-0.08, 0.1 - 0.2 * k / steps, 0.0] for k in range(steps + 1)]
    solver.set_tool(tips[0], axis, teleport=True)
    history = []
    for k in range(1, steps + 1):
        k1 = k if k < pause.start else max(pause.start - 1, k - delay)  # world 1's comb waits while paused
        solver.set_paused([False, k in pause])
        solver.set_tool(np.stack([tips[k], tips[k1]]), axis)
        before = solver.get_state()
        solver.step()
        state = solver.get_state()
        history.append(state)
        if k in pause:
            assert np.array_equal(state.positions[1], before.positions[1])
            assert np.array_equal(state.velocities[1], before.velocities[1])
            assert np.array_equal(state.gravity_on[1], before.gravity_on[1])
            assert solver.tool_force()[1].tolist() == [0.0, 0.0, 0.0]
    assert solver.paused_worlds().tolist() == [False, False]
    assert np.abs(history[-1].positions[0] - history[0].positions[0]).max() > 5e-3  # the comb moved hair
    late = history[-1 - delay]
    np.testing.assert_allclose(history[-1].positions[1], late.positions[0], atol=1e-6)
    np.testing.assert_allclose(history[-1].velocities[1], late.velocities[0], atol=1e-4)
    assert np.array_equal(history[-1].gravity_on[1], late.gravity_on[0])


def test_roots_follow_a_moving_head_exactly():
    from scipy.spatial.transform import Rotation

    hair = spiky_hair()
    solver = HairSolver(hair, config(), device="cpu")
    for step in range(1, 11):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", 2.0 * step, degrees=True).as_matrix()
        T[:3, 3] = [0.002 * step, 0.0, 0.001 * step]
        solver.set_head_pose(T)
        solver.step()
        roots_head = solver.positions("head")[0, :, :2]
        np.testing.assert_allclose(roots_head, hair[:, :2], atol=2e-6)
        world = solver.positions("world")[0, :, 0]
        np.testing.assert_allclose(world, hair[:, 0] @ T[:3, :3].T + T[:3, 3], atol=2e-6)


def test_hair_keeps_up_with_a_head_moving_faster_than_max_speed():
    # The speed bound is relative to the head: hair carried along at 3 m/s keeps its shape on the head.
    hair = spiky_hair()
    cfg = scheduled(gravity_mode="off", max_speed=1.0, damping=1.0)  # damping acts in the world frame
    solver = HairSolver(hair, cfg, device="cpu")
    moving = np.zeros((1, *hair.shape))
    moving[..., 0] = 3.0
    solver.set_state(dataclasses.replace(solver.get_state(), velocities=moving))
    T = np.eye(4)
    for step in range(1, 11):
        T[:3, 3] = [3.0 * cfg.dt * step, 0.0, 0.0]
        solver.set_head_pose(T)
        solver.step()
        assert np.abs(solver.positions("head")[0] - hair).max() < 1e-3, step
    speeds = np.linalg.norm(solver.get_state().velocities, axis=-1)
    np.testing.assert_allclose(speeds, 3.0, rtol=1e-3)


def test_the_comb_passes_over_root_hair_within_its_reach_plus_a_particle_of_the_clamped_root():
    strand = straight_strand_above_the_head(12, 0.003, axis=2)
    cfg = SimConfig.preset("paper")  # comb radius 4 mm, particle radius 5 mm: 14 mm of root hair
    solver = HairSolver(strand, cfg, device="cpu")
    arc_from_clamp = 0.003 * (np.arange(12) - 1)
    expected = (arc_from_clamp > 0) & (arc_from_clamp < 0.014)
    np.testing.assert_array_equal(solver.comb_passes_over[0, 0], expected)
    assert expected.sum() == 4  # vertices 2-5
    assert not HairSolver(strand, cfg.replace(roots_slip_under_comb=False), device="cpu").comb_passes_over.any()


def test_the_comb_still_combs_the_outer_half_of_a_strand_shorter_than_its_root_reach():
    # 12 mm of strand past the clamp, 2 mm segments: the paper's 14 mm root reach would cover all of it
    strand = straight_strand_above_the_head(7, 0.002)
    cfg = SimConfig.preset("paper").replace(gravity_mode="off", inter_strand_contacts=False)
    solver = HairSolver(strand, cfg, device="cpu")
    arc_from_clamp = 0.002 * (np.arange(7) - 1)
    np.testing.assert_array_equal(solver.comb_passes_over[0, 0], (arc_from_clamp > 0) & (arc_from_clamp < 0.006))
    # A comb swept sideways across the strand's outer half (from 2 cm off, 0.25 m/s) bends it out of its way,
    # kept outside its core; the stiff short strand springs back once the comb has passed
    axis = np.array([0.0, 0.0, 1.0])
    deflection = []
    for k in range(21):
        tip = np.array([0.011, -0.02 + 0.0025 * k, 0.52])
        solver.set_tool(tip, axis, active=True, teleport=k == 0)
        solver.step()
        x = solver.positions()[0, 0]
        deflection.append(x[-1, 1] - strand[0, -1, 1])
        assert (
            checks.tool_penetration(
                x,
                tip,
                axis,
                cfg.tool_length,
                cfg.tool_radius + cfg.particle_radius,
                passes_over=solver.comb_passes_over[0, 0],
            )
            < 1e-3
        )
    assert max(deflection) > 0.008
    assert abs(deflection[-1]) < 1e-3
    np.testing.assert_array_equal(solver.positions()[0, 0, :2], strand[0, :2].astype(np.float32))


def test_a_comb_beside_the_clamped_root_does_not_lever_the_first_free_vertex():
    # The comb's core passes 1 mm from the pinned segment (1, 2), 0.5 mm from vertex 1: moving only vertex 2
    # to clear that point would take it 10 cm in one substep. Vertex 2 itself is clear of the comb.
    strand = straight_strand_above_the_head(8, 0.01)
    cfg = SimConfig.preset("cpu-small").replace(gravity_mode="off", inter_strand_contacts=False)
    solver = HairSolver(strand, cfg, device="cpu")
    solver.set_tool(np.array([0.0105, 0.001, 0.52]), np.array([0.0, 0.0, 1.0]), active=True, teleport=True)
    solver.step()
    assert np.abs(solver.positions()[0] - strand).max() < 1e-4


def test_solver_options_validate_and_the_old_keywords_still_map_onto_them():
    hair = spiky_hair(strands=6, vertices=6)
    for field, value, expected in (
        ("lanes_per_strand", 0, "None or in 1..1024"),
        ("contact_cells_per_reach", 4, "None or in 1..3"),
        ("contact_threads", 0, "None or >= 1"),
        ("use_graph", "yes", "None, True or False"),
    ):
        with pytest.raises(ConfigError, match=f"SolverOptions.{field}: expected {expected}, got {value!r}"):
            SolverOptions(**{field: value}).validate()
    assert SolverOptions().validate() == SolverOptions()
    with pytest.warns(DeprecationWarning, match="split_sweep"):
        legacy = HairSolver(hair, config(), device="cpu", split_sweep=True, contact_threads=1)
    assert legacy.options == SolverOptions(split_sweep=True, contact_threads=1) and legacy.split_sweep
    with pytest.warns(DeprecationWarning):  # on top of the options given
        both = HairSolver(hair, config(), device="cpu", options=SolverOptions(contact_threads=1), split_sweep=True)
    assert both.options == legacy.options
    with pytest.raises(TypeError, match="unexpected keyword argument 'lanes'"):
        HairSolver(hair, config(), device="cpu", lanes=4)


@pytest.mark.cuda
def test_cuda_matches_cpu():
    hair = spiky_hair()
    cpu = run(HairSolver(hair, config(), device="cpu"), 10)
    gpu = run(HairSolver(hair, config(), device="cuda:0"), 10)
    np.testing.assert_allclose(gpu, cpu, atol=1e-4)


@pytest.mark.cuda
def test_cuda_graph_needs_the_memory_pool_and_replays_the_uncaptured_step():
    hair = spiky_hair()
    eager = run(HairSolver(hair, config(), device="cuda:0", options=SolverOptions(use_graph=False)), 10)
    captured = run(HairSolver(hair, config(), device="cuda:0", options=SolverOptions(use_graph=True)), 10)
    np.testing.assert_allclose(captured, eager, atol=1e-5)
    device = wp.get_device("cuda:0")
    pooled = wp.is_mempool_enabled(device)
    try:
        wp.set_mempool_enabled(device, False)
        with pytest.raises(ConfigError, match="memory pool"):
            HairSolver(hair, config(), device="cuda:0", options=SolverOptions(use_graph=True))
        assert not HairSolver(hair, config(), device="cuda:0")._use_graph  # the default steps uncaptured
    finally:
        wp.set_mempool_enabled(device, pooled)


def test_comb_sweep_moves_the_upper_hair():
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    solver = HairSolver(hair, config(), device="cpu")
    assert comb_sweep(solver, hair, 40) > 0.0
    assert np.abs(solver.positions()[0] - hair).max() > 5e-3


def test_split_sweep_gives_the_fused_solve_bits_on_the_cpu():
    """The follow-the-leader sweep and velocity update in kernels of their own (`split_sweep`): positions,
    velocities, sleeping strands and the comb's load equal the fused solve's, with strands asleep and awake."""
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    states = []
    for split in (False, True):
        solver = HairSolver(hair, scheduled(), device="cpu", options=SolverOptions(split_sweep=split))
        peak = comb_sweep(solver, hair, 30)
        state = solver.get_state()
        states.append((state.positions, state.velocities, state.resting, peak))
    assert states[0][3] > 0.0 and 0 < states[0][2].sum() < 60
    for fused, split in zip(*states):
        np.testing.assert_array_equal(fused, split)


@pytest.mark.cuda
@pytest.mark.parametrize(
    "lanes, registers, split", [(None, None, False), (96, None, False), (None, 64, False), (None, None, True)]
)
@pytest.mark.parametrize("gravity", ["always", "scheduled"])
def test_cuda_strand_blocks_match_the_cpu_sweep_under_the_comb(lanes, registers, split, gravity):
    # 40 vertices: the default 32 lanes loop twice over a strand, 96 leave lanes idle; every barrier matters.
    # Scheduled gravity: the strands the comb misses sleep (whole blocks return early on CUDA). A register
    # cap spills to local memory: the same arithmetic. The split sweep runs in kernels of its own.
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    cfg = config() if gravity == "always" else scheduled()
    finals = []
    for device, lanes_per_strand, cap in (("cpu", None, None), ("cuda:0", lanes, registers)):
        options = SolverOptions(
            lanes_per_strand=lanes_per_strand, solve_registers=cap, split_sweep=split and device != "cpu"
        )
        solver = HairSolver(hair, cfg, device=device, options=options)
        comb_sweep(solver, hair, 40)
        finals.append(solver.positions())
        if gravity == "scheduled":
            assert 0 < solver.get_state().resting.sum() < 60, device
    # Contacts amplify CUDA's different rounding (FMA contraction), so compare the bulk, and check physics on
    # the CUDA result itself: a missing barrier shows as torn strands and scattered vertices, not as rounding.
    gap = np.linalg.norm(finals[1] - finals[0], axis=-1)
    assert np.quantile(gap, 0.95) < 1e-3, (np.quantile(gap, 0.95), gap.max())
    assert checks.max_stretch(finals[1][0], hair) < 0.01


def test_pose_conversion_round_trips_including_half_turns():
    from scipy.spatial.transform import Rotation

    from hairbot.sim.frames import matrix, pose7

    rots = Rotation.random(50, random_state=0).as_matrix()
    half_turns = Rotation.from_rotvec(
        np.pi * np.array([[1, -1, 0], [0, 1, 1], [1, 0, 0]]) / np.array([[np.sqrt(2)], [np.sqrt(2)], [1.0]])
    ).as_matrix()
    T = np.tile(np.eye(4), (53, 1, 1))
    T[:, :3, :3] = np.concatenate([rots, half_turns])
    T[:, :3, 3] = np.random.default_rng(0).normal(size=(53, 3))
    np.testing.assert_allclose(matrix(pose7(T)), T, atol=1e-12)
