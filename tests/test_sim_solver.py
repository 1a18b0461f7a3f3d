"""Solver mechanics: input validation, divergence detection, determinism, batching."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp

from hairbot.errors import ConfigError, SimulationDiverged
from hairbot.head import default_head
from hairbot.sim import HairInputError, HairSolver, SimConfig, SolverOptions, checks


def spiky_hair(strands: int = 40, vertices: int = 12, length: float = 0.06, seed: int = 0) -> np.ndarray:
    """Straight strands along the scalp normals: simple, valid (outside the head) test hair."""
    roots, normals = default_head().sample_surface(strands, np.random.default_rng(seed))
    t = np.linspace(0.0, length, vertices)
    return (roots[:, None] + normals[:, None] * t[None, :, None]).astype(np.float32)


def config(**changes) -> SimConfig:
    return SimConfig.preset("cpu-small").replace(gravity_mode="always", **changes)


def run(solver: HairSolver, steps: int) -> np.ndarray:
    for _ in range(steps):
        solver.step()
    return solver.positions()


def straight_strand_above_the_head(vertices: int, segment: float, axis: int = 0) -> np.ndarray:
    """[1, vertices, 3]: one straight strand from (0, 0, 0.6) along `axis`, far from the head."""
    strand = np.zeros((1, vertices, 3))
    strand[0, :, axis] = segment * np.arange(vertices)
    return strand + [0.0, 0.0, 0.6]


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
        assert checks.tool_penetration(x, tip, axis, cfg.tool_length, cfg.tool_radius + cfg.particle_radius,
                                       passes_over=solver.comb_passes_over[0, 0]) < 1e-3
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
    for field, value, expected in (("lanes_per_strand", 0, "None or in 1..1024"),
                                   ("contact_cells_per_reach", 4, "None or in 1..3"),
                                   ("contact_threads", 0, "None or >= 1"), ("use_graph", "yes", "None, True or False")):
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


def comb_sweep(solver: HairSolver, hair: np.ndarray, steps: int) -> float:
    """A horizontal comb (axis x) swept front to back through the upper hair; returns the peak comb force."""
    top = hair[hair[..., 2] > np.quantile(hair[..., 2], 0.7)]
    centre = top.mean(axis=0)
    axis = np.array([1.0, 0.0, 0.0])
    peak = 0.0
    for k in range(steps + 1):
        tip = centre - 0.08 * axis + np.array([0.0, 0.1 - 0.2 * k / steps, 0.0])
        solver.set_tool(tip, axis, teleport=k == 0)
        if k:
            solver.step()
            peak = max(peak, float(np.linalg.norm(solver.tool_force(), axis=-1).max()))
    return peak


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
@pytest.mark.parametrize("lanes, registers, split", [(None, None, False), (96, None, False), (None, 64, False),
                                                     (None, None, True)])
@pytest.mark.parametrize("gravity", ["always", "scheduled"])
def test_cuda_strand_blocks_match_the_cpu_sweep_under_the_comb(lanes, registers, split, gravity):
    # 40 vertices: the default 32 lanes loop twice over a strand, 96 leave lanes idle; every barrier matters.
    # Scheduled gravity: the strands the comb misses sleep (whole blocks return early on CUDA). A register
    # cap spills to local memory: the same arithmetic. The split sweep runs in kernels of its own.
    hair = spiky_hair(strands=60, vertices=40, length=0.12)
    cfg = config() if gravity == "always" else scheduled()
    finals = []
    for device, lanes_per_strand, cap in (("cpu", None, None), ("cuda:0", lanes, registers)):
        options = SolverOptions(lanes_per_strand=lanes_per_strand, solve_registers=cap,
                                split_sweep=split and device != "cpu")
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
    half_turns = Rotation.from_rotvec(np.pi * np.array([[1, -1, 0], [0, 1, 1], [1, 0, 0]]) / np.array(
        [[np.sqrt(2)], [np.sqrt(2)], [1.0]])).as_matrix()
    T = np.tile(np.eye(4), (53, 1, 1))
    T[:, :3, :3] = np.concatenate([rots, half_turns])
    T[:, :3, 3] = np.random.default_rng(0).normal(size=(53, 3))
    np.testing.assert_allclose(matrix(pose7(T)), T, atol=1e-12)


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
        cfg = SimConfig.preset("cpu-small").replace(gravity_mode="off", rest_speed=rest_speed,
                                                    inter_strand_contacts=False)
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


def scheduled(**changes) -> SimConfig:
    """cpu-small with the paper's gravity scheduling: undisturbed strands rest (and sleep)."""
    return SimConfig.preset("cpu-small").replace(**changes)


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


def test_head_slack_bounds_hold_against_brute_force_samples_of_the_distance_grid():
    """A particle within its slack skips the head's distance field: sound only if the sampled distance changes
    no faster than the Lipschitz bound, and points outside the grid are at least the boundary clearance away."""
    from hairbot.sim.rest_data import distance_grid_bounds

    head = default_head()
    lipschitz, boundary = distance_grid_bounds(head.sdf_grid, head.voxel)
    assert lipschitz >= np.sqrt(3.0) and boundary > 0.0
    rng = np.random.default_rng(0)
    lo, hi = head.origin, head.origin + head.voxel * (np.array(head.sdf_grid.shape) - 1)
    a = rng.uniform(lo, hi, (20000, 3))
    b = np.clip(a + rng.normal(0.0, 0.004, a.shape), lo, hi)
    change = np.abs(head.sdf(a) - head.sdf(b))
    assert (change <= lipschitz * np.linalg.norm(a - b, axis=1) + 1e-9).all()
    g = head.sdf_grid
    for face in (g[0], g[-1], g[:, 0], g[:, -1], g[:, :, 0], g[:, :, -1]):
        assert face.min() >= boundary
    # Steep grids (not exact distances) get a larger bound.
    steep, _ = distance_grid_bounds(3.0 * g, head.voxel)
    assert steep == pytest.approx(3.0 * lipschitz)


def test_comb_slack_never_skips_a_contact_the_full_test_finds():
    """`tool_slack` lets a particle skip the comb test while it stays within the slack of its substep-start
    position: check against the full continuous test on random particles around a moving, turning comb."""
    import warp as wp

    from hairbot.sim import kernels

    @wp.kernel
    def probe(xs: wp.array(dtype=wp.vec3), xp: wp.array(dtype=wp.vec3), tip0: wp.vec3, axis0: wp.vec3,
              tip1: wp.vec3, axis1: wp.vec3, tool: kernels.ToolCollider, radius: float,
              slack: wp.array(dtype=float), hit: wp.array(dtype=int)):
        i = wp.tid()
        slack[i] = kernels.tool_slack(xs[i], tool, tip0, axis0, tip1, axis1, radius)
        _, _, _, h = kernels.tool_contact(xp[i], xs[i], tool, tip0, axis0, tip1, axis1, radius, i)
        hit[i] = int(h)

    rng = np.random.default_rng(0)
    n = 40000
    tool = kernels.ToolCollider()
    tool.radius, tool.length, tool.friction = 0.004, 0.16, 0.3
    tool.slack = wp.full(n, -1.0, dtype=float, device="cpu")  # -1: the probe's contact test never skips
    axis0 = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    axis1 = np.array([0.1, 0.25, 1.0]) / np.linalg.norm([0.1, 0.25, 1.0])  # turned ~6 degrees
    tip0, tip1 = np.zeros(3), np.array([0.004, -0.002, 0.001])  # moved 4.6 mm in the substep
    xs = rng.uniform([-0.03, -0.03, -0.02], [0.03, 0.03, 0.05], (n, 3))
    xp = xs + rng.normal(0.0, 0.006, (n, 3))
    slack = wp.zeros(n, dtype=float, device="cpu")
    hit = wp.zeros(n, dtype=int, device="cpu")
    vec = lambda a: wp.vec3(*a.astype(np.float32))  # noqa: E731
    wp.launch(probe, n, inputs=[wp.array(xs, dtype=wp.vec3, device="cpu"), wp.array(xp, dtype=wp.vec3, device="cpu"),
                                vec(tip0), vec(axis0), vec(tip1), vec(axis1), tool, 0.005, slack, hit], device="cpu")
    skip = np.linalg.norm(xp - xs, axis=1) < slack.numpy()
    hits = hit.numpy().astype(bool)
    assert skip.sum() > n // 4 and hits.sum() > 100  # both cases well represented
    assert not (skip & hits).any()


def test_comb_margins_never_skip_a_segment_the_full_test_corrects():
    """A segment whose ends' `comb_margin`s exceed its length skips the segment-vs-comb test: check against
    the full test on random segments around a moving, turning comb, and that the bound is not vacuous."""
    import warp as wp

    from hairbot.sim import kernels

    @wp.kernel
    def probe(xs: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), tip0: wp.vec3, axis0: wp.vec3,
              tip1: wp.vec3, axis1: wp.vec3, tool: kernels.ToolCollider, radius: float,
              inv_mass: wp.array(dtype=float), skip: wp.array(dtype=int), hit: wp.array(dtype=int)):
        k = wp.tid()
        i, j = 2 * k, 2 * k + 1
        mi = kernels.comb_margin(x[i], xs[i], kernels.tool_slack(xs[i], tool, tip0, axis0, tip1, axis1, radius))
        mj = kernels.comb_margin(x[j], xs[j], kernels.tool_slack(xs[j], tool, tip0, axis0, tip1, axis1, radius))
        skip[k] = int(kernels.segment_clear_of_comb(mi, mj, wp.length(x[j] - x[i])))
        hit[k] = int(kernels.collide_tool_segment(x, inv_mass, i, j, tool, tip1, axis1, radius))

    rng = np.random.default_rng(1)
    n = 40000  # segments
    tool = kernels.ToolCollider()
    tool.radius, tool.length, tool.friction = 0.004, 0.16, 0.3
    axis0 = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    axis1 = np.array([0.1, 0.25, 1.0]) / np.linalg.norm([0.1, 0.25, 1.0])
    tip0, tip1 = np.zeros(3), np.array([0.004, -0.002, 0.001])
    # Half at random, half passing the comb's core at 0.5-2 contact distances with both ends farther off:
    # the cases where the ends' clearances alone would wrongly clear the segment.
    reach = tool.radius + 0.005
    ends = rng.uniform([-0.03, -0.03, -0.02], [0.03, 0.03, 0.05], (n // 2, 1, 3))
    ends = np.concatenate([ends, ends + rng.normal(0.0, 0.004, (n // 2, 1, 3))], axis=1)
    side = np.cross(axis1, rng.normal(size=(n // 2, 3)))
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    along = np.cross(axis1, side)
    middle = tip1 + axis1 * rng.uniform(0.0, tool.length, (n // 2, 1)) + side * rng.uniform(0.5, 2.0, (n // 2, 1)) * reach
    passing = np.stack([middle - along * rng.uniform(0.002, 0.04, (n // 2, 1)),
                        middle + along * rng.uniform(0.002, 0.04, (n // 2, 1))], axis=1)
    x = np.concatenate([ends, passing]).reshape(2 * n, 3)
    xs = x - rng.normal(0.0, 0.001, x.shape)  # where they started the substep
    skip = wp.zeros(n, dtype=int, device="cpu")
    hit = wp.zeros(n, dtype=int, device="cpu")
    vec = lambda a: wp.vec3(*a.astype(np.float32))  # noqa: E731
    wp.launch(probe, n, inputs=[wp.array(xs, dtype=wp.vec3, device="cpu"), wp.array(x, dtype=wp.vec3, device="cpu"),
                                vec(tip0), vec(axis0), vec(tip1), vec(axis1), tool, 0.005,
                                wp.ones(2 * n, dtype=float, device="cpu"), skip, hit], device="cpu")
    skips, hits = skip.numpy().astype(bool), hit.numpy().astype(bool)
    assert skips.sum() > n // 4 and hits.sum() > 100  # both cases well represented
    assert not (skips & hits).any()


def dense_contact_scene(worlds: int = 1) -> dict:
    """Dense random particles of 300 strands x 10 vertices per world, 30 within 2 r of each; most moved
    since the substep started, some at rest (they get the scattered share), a few pinned; world w is world 0
    moved along x by w cm, so the worlds overlap in space (only the world filter keeps them apart)."""
    rng = np.random.default_rng(0)
    strands, vertices, radius = 300, 10, 0.004
    n = strands * vertices
    x_start = rng.uniform(-0.03, 0.03, (n, 3)).astype(np.float32)
    x = x_start + rng.normal(0.0, 0.002, (n, 3)).astype(np.float32)
    x[::7] = x_start[::7]
    inv_mass = np.ones(n, np.float32)
    inv_mass[::50] = 0.0
    shift = np.repeat(np.arange(worlds, dtype=np.float32), n)[:, None] * np.array([0.01, 0.0, 0.0], np.float32)
    return {"x": np.tile(x, (worlds, 1)) + shift, "x_start": np.tile(x_start, (worlds, 1)) + shift,
            "inv_mass": np.tile(inv_mass, worlds), "radius": radius, "friction": 0.1, "strands": strands,
            "vertices": vertices,
            "per_world": n, "worlds": worlds}


def inter_strand_corrections(scene: dict, device: str, threads: int, cells_per_reach: int = 1,
                             stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """One inter-strand contact pass of the solver's kernels over a scene: (summed corrections, counts)."""
    import warp as wp

    from hairbot.sim import contacts

    arr = lambda a, dt=wp.vec3: wp.array(a, dtype=dt, device=device)  # noqa: E731
    x, inv_mass = arr(scene["x"]), arr(scene["inv_mass"], float)
    grid = contacts.ContactGrid(scene["worlds"], scene["strands"], scene["vertices"], scene["radius"],
                                wp.get_device(device), cells_per_reach,
                                np.full(scene["worlds"] * scene["strands"], stride, np.int32))
    grid.build(x, arr(scene["x_start"]), inv_mass)
    grid.collide(scene["radius"], scene["friction"], threads)
    n, particle = len(scene["x"]), grid.sorted.order.numpy()[: grid.count]  # sorted slot -> particle
    delta, count = np.zeros((n, 3), np.float32), np.zeros(n, np.float32)
    delta[particle], count[particle] = grid.delta.numpy(), grid.hits.numpy()
    return delta, count


def brute_force_corrections(scene: dict, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The contact pass's rule over all pairs of contact particles (every stride-th vertex back from each tip,
    standing for stride vertices: inverse mass over stride), in float64 (see `inter_strand_contacts`)."""
    x, xs, w = (scene[k].astype(np.float64) for k in ("x", "x_start", "inv_mass"))
    w = w / stride
    n, reach, mu = len(x), 2.0 * scene["radius"], scene["friction"]
    strand, world = np.arange(n) // scene["vertices"], np.arange(n) // scene["per_world"]
    member = (scene["vertices"] - 1 - np.arange(n) % scene["vertices"]) % stride == 0
    moving = np.linalg.norm(scene["x"] - scene["x_start"], axis=1) > 1e-6  # contacts.MOVING_M
    delta, count = np.zeros((n, 3)), np.zeros(n)
    for p in np.flatnonzero(moving & (w > 0) & member):
        d = x[p] - x
        dist = np.linalg.norm(d, axis=1)
        target = np.minimum(reach, np.linalg.norm(xs[p] - xs, axis=1))
        js = np.flatnonzero(member & (strand != strand[p]) & (world == world[p]) & (dist >= 1e-9) & (dist < target))
        nrm = d[js] / dist[js, None]
        pen = target[js] - dist[js]
        rel = (x[p] - xs[p]) - (x[js] - xs[js])
        rel_t = rel - nrm * np.sum(rel * nrm, axis=1, keepdims=True)
        lt = np.linalg.norm(rel_t, axis=1)
        scale = np.where(lt > 1e-9, np.minimum(mu * pen / np.maximum(lt, 1e-30), 1.0), 0.0)
        corr = nrm * pen[:, None] - rel_t * scale[:, None]
        share = w[js] / (w[p] + w[js])
        delta[p] += (corr * (1.0 - share)[:, None]).sum(axis=0)
        count[p] += len(js)
        resting = js[(w[js] > 0) & ~moving[js]]
        np.add.at(delta, resting, -corr[(w[js] > 0) & ~moving[js]] * share[(w[js] > 0) & ~moving[js], None])
        np.add.at(count, resting, 1.0)
    return delta, count


def test_contact_pass_finds_every_pair_and_correction_of_brute_force():
    """The sorted-grid contact pass against all pairs, with two overlapping worlds: the same pairs (counts)
    and the same summed corrections, for one thread per particle (CPU) and per row of cells (CUDA's form)."""
    scene = dense_contact_scene(worlds=2)
    d_ref, c_ref = brute_force_corrections(scene)
    assert c_ref.sum() > 10 * len(c_ref)  # dense: most particles have many partners
    for threads, cells_per_reach in ((1, 1), (4, 1), (9, 1), (1, 2), (25, 2), (1, 3)):
        d, c = inter_strand_corrections(scene, "cpu", threads, cells_per_reach)
        same = c == c_ref
        assert same.mean() > 0.999, (~same).sum()  # float32 against float64 right at a contact distance
        np.testing.assert_allclose(d[same], d_ref[same], atol=2e-6)
    # Contact particles every third vertex back from each tip (`contact_strides`): 0, 3, 6, 9 of 10.
    d_ref, c_ref = brute_force_corrections(scene, stride=3)
    members = np.arange(len(c_ref)) % scene["vertices"] % 3 == 0
    assert c_ref[members].sum() > 3 * members.sum() and not c_ref[~members].any()
    d, c = inter_strand_corrections(scene, "cpu", 1, 2, stride=3)
    same = c == c_ref
    assert same.mean() > 0.999, (~same).sum()
    np.testing.assert_allclose(d[same], d_ref[same], atol=2e-6)


def test_contact_particles_are_strided_back_from_each_tip_within_the_spacing():
    from hairbot.sim import contacts

    rng = np.random.default_rng(3)
    worlds, strands, vertices, radius, spacing = 2, 30, 25, 0.005, 0.85
    lengths = rng.uniform(0.01, 0.3, (worlds, strands))  # 0.4 mm .. 12.5 mm between vertices
    direction = rng.normal(size=(worlds, strands, 1, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    rest = direction * np.linspace(0.0, 1.0, vertices)[:, None] * lengths[..., None, None]
    strides = contacts.contact_strides(rest, radius, spacing)
    seg = lengths.reshape(-1) / (vertices - 1)
    assert np.all((strides * seg <= spacing * 2 * radius) | (strides == 1))  # within the spacing ...
    assert np.all(((strides + 1) * seg > spacing * 2 * radius) | (strides == vertices - 1))  # ... the largest
    assert strides.min() == 1 and strides.max() > 10
    members = contacts.strided_members(strides, vertices)
    g, v = np.divmod(members, vertices)
    for strand in range(worlds * strands):
        own = v[g == strand]
        assert own[-1] == vertices - 1 and own[0] < strides[strand]  # the tip, and none left out at the root
        assert np.all(np.diff(own) == strides[strand])
    np.testing.assert_array_equal(contacts.contact_strides(rest, radius, 0.0), 1)


def test_contact_corrections_move_the_vertices_between_contact_particles_by_their_hat_weights():
    import warp as wp

    from hairbot.sim import contacts

    strands, vertices = 3, 11
    strides = np.array([1, 3, 4], np.int32)  # contact particles 0..10 / 1, 4, 7, 10 / 2, 6, 10
    rng = np.random.default_rng(4)
    delta = rng.normal(size=(strands * vertices, 3)).astype(np.float32)
    count = rng.integers(0, 3, strands * vertices).astype(np.float32)
    members = contacts.strided_members(strides, vertices)
    count[np.setdiff1d(np.arange(len(count)), members)] = 0.0
    inv_mass = np.ones(strands * vertices, np.float32)
    inv_mass[::vertices] = 0.0  # roots stay
    x = rng.normal(size=(strands * vertices, 3)).astype(np.float32)
    arr = lambda a, dt=wp.vec3: wp.array(a, dtype=dt, device="cpu")  # noqa: E731
    out, awake = arr(x), wp.zeros(strands, dtype=int, device="cpu")
    slots = rng.permutation(len(x)).astype(np.int32)  # particle -> the slot holding its sums
    delta_in_slots, count_in_slots = np.zeros_like(delta), np.zeros_like(count)
    delta_in_slots[slots], count_in_slots[slots] = delta, count
    wp.launch(contacts.apply_contact_deltas, len(x), device="cpu",
              inputs=[out, arr(inv_mass, float), arr(delta_in_slots), arr(count_in_slots, float), arr(slots, int),
                      0.5, arr(strides, int), awake, vertices])
    averaged = np.where(count[:, None] > 0, delta * 0.5 / np.maximum(count, 1)[:, None], 0.0)
    expected = x.copy()
    for g, m in enumerate(strides):
        own = [c for c in range(vertices) if (vertices - 1 - c) % m == 0]
        for v in range(1, vertices):
            weight = np.array([max(0.0, 1.0 - abs(v - c) / m) for c in own])
            expected[g * vertices + v] += weight @ averaged[g * vertices + np.array(own)]
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-6)
    np.testing.assert_array_equal(awake.numpy(), [1, 1, 1])


def test_a_strand_swung_into_another_meets_it_as_when_every_particle_takes_part():
    """Two strands of vertices 1 mm apart (paper-sized 5 mm particles), one swung into the other at 0.2 m/s:
    with contact particles every 8th vertex (`contact_spacing` 0.85) the strands come as close and the struck
    one moves as far as with every vertex in contact (a contact particle's correction moves the vertices it
    stands for; applied to it alone, the strand's constraints pulled it back and the strands met at 3.4 mm)."""
    hair = spiky_hair(strands=40, vertices=60, length=0.06)
    roots = hair[:, 0]
    dist = np.linalg.norm(roots[:, None] - roots[None], axis=-1) + np.eye(len(hair))
    dist[dist < 0.012] = 1.0  # two strands that start clear of each other (> 2 r)
    a, b = np.unravel_index(np.argmin(dist), dist.shape)
    pair = hair[[a, b]]
    closest, moved = {}, {}
    for spacing in (0.0, 0.85):
        solver = HairSolver(pair, scheduled(gravity_mode="off", particle_radius=0.005, contact_spacing=spacing),
                            device="cpu")
        assert solver.contact_grid.strides.numpy().tolist() == ([1, 1] if spacing == 0 else [8, 8])
        state = solver.get_state()
        push = np.zeros_like(state.velocities)
        push[0, 0, 2:] = (pair[1, 2:] - pair[0, 2:]) / dist[a, b] * 0.2
        solver.set_state(dataclasses.replace(state, velocities=push))
        closest[spacing] = np.inf
        for _ in range(40):
            x = run(solver, 1)[0]
            closest[spacing] = min(closest[spacing], polyline_distance(x[0, 2:], x[1, 2:]))
        moved[spacing] = np.abs(x[1] - pair[1]).max()
    assert 0.0085 < closest[0.0] < 0.0100 and moved[0.0] > 0.02  # they touched, and the struck strand swung
    assert closest[0.85] == pytest.approx(closest[0.0], abs=5e-4), closest
    assert moved[0.85] == pytest.approx(moved[0.0], rel=0.1), moved


def polyline_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Least distance between two polylines (segment pairs sampled finely: exact to ~0.01 mm here)."""
    t = np.linspace(0.0, 1.0, 21)[:, None]
    dense = lambda c: (c[:-1, None] * (1 - t) + c[1:, None] * t).reshape(-1, 3)  # noqa: E731
    return float(np.linalg.norm(dense(p)[:, None] - dense(q)[None], axis=-1).min())


@pytest.mark.cuda
def test_cuda_contact_pass_finds_the_pairs_and_corrections_of_brute_force():
    scene = dense_contact_scene(worlds=2)
    for stride in (1, 3):
        d_ref, c_ref = brute_force_corrections(scene, stride)
        for cells, threads in ((2, 25), (2, 7), (1, 9)):  # half-width cells (one world), full-width (batches)
            d, c = inter_strand_corrections(scene, "cuda:0", threads, cells_per_reach=cells, stride=stride)
            same = c == c_ref  # CUDA contracts multiply-adds (FMA): a pair at its contact distance may go either way
            assert same.mean() > 0.999, (cells, threads, (~same).sum())
            np.testing.assert_allclose(d[same], d_ref[same], atol=2e-6)


def test_contact_grid_lists_the_moving_free_slots_in_cell_order():
    """The contact pass takes the j-th query (`SortedParticles.queries`): exactly the sorted slots of free
    particles that left their substep start by more than MOVING_M, ascending, and their count."""
    import warp as wp

    from hairbot.sim import contacts

    scene = dense_contact_scene(worlds=2)
    arr = lambda a, dt=wp.vec3: wp.array(a, dtype=dt, device="cpu")  # noqa: E731
    grid = contacts.ContactGrid(2, scene["strands"], scene["vertices"], scene["radius"], wp.get_device("cpu"))
    for x in (scene["x"], scene["x_start"]):  # most moving; then none
        grid.build(arr(x), arr(scene["x_start"]), arr(scene["inv_mass"], float))
        order = grid.sorted.order.numpy()[: grid.count]
        moved = np.linalg.norm(x[order] - scene["x_start"][order], axis=1) > float(contacts.MOVING_M)
        expected = np.flatnonzero(moved & (scene["inv_mass"][order] > 0))
        count = int(grid.sorted.query_count.numpy()[0])
        assert count == len(expected)
        np.testing.assert_array_equal(grid.sorted.queries.numpy()[:count], expected)
    assert count == 0


def test_contact_grid_sorts_each_world_by_cell_and_wraps_only_far_cells():
    import warp as wp

    from hairbot.sim import contacts

    for particles in (1, 100, 6400, 200_000):
        dim = contacts.slots_per_axis(particles)
        assert dim & (dim - 1) == 0 and 16 <= dim <= 64 and (dim == 64 or dim**3 >= 4 * particles)
    rng = np.random.default_rng(1)
    assert contacts.cells_per_reach(rng.uniform(0.0, 0.02, (1000, 3)), 0.005) == 2  # 125 per 1 cm cell: dense
    assert contacts.cells_per_reach(rng.uniform(0.0, 1.0, (1000, 3)), 0.005) == 1  # about one per cell: sparse
    dense = rng.uniform(0.0, 0.02, (1000, 3))  # on CUDA a large batch fills the device with full-width cells
    assert contacts.cells_per_reach(dense, 0.005, contacts.CUDA_FULL_CELLS_FROM - 1, cuda=True) == 2
    assert contacts.cells_per_reach(dense, 0.005, contacts.CUDA_FULL_CELLS_FROM, cuda=True) == 1
    assert contacts.cells_per_reach(dense, 0.005, contacts.CUDA_FULL_CELLS_FROM, cuda=False) == 2
    hair = spiky_hair(strands=20, vertices=8, length=0.05)
    assert HairSolver(hair, scheduled(), device="cpu").contact_threads == 1
    with pytest.raises(ConfigError, match=r"contact_threads: expected 1\.\.9 \(the rows of contact cells"):
        HairSolver(hair, scheduled(), device="cpu", options=SolverOptions(contact_threads=10))
    with pytest.raises(ConfigError, match="overflow the int32 sort keys; run at most 8191 worlds"):
        contacts.ContactGrid(9000, 2000, 100, 0.005, wp.get_device("cpu"))
    with pytest.raises(ConfigError, match="strands a solver's contact pass can tell apart"):
        contacts.ContactGrid(2**16, 2**8 + 1, 2, 0.005, wp.get_device("cpu"))
    scene = dense_contact_scene(worlds=2)
    x = scene["x"].copy()
    x[5] = np.nan  # a diverged particle must not index a cell
    grid = contacts.ContactGrid(2, scene["strands"], scene["vertices"], 0.004, wp.get_device("cpu"))
    grid.build(*(wp.array(a, dtype=dt, device="cpu") for a, dt in
                 ((x, wp.vec3), (scene["x_start"], wp.vec3), (scene["inv_mass"], float))))
    s = grid.sorted
    order, tagged = s.order.numpy()[: len(x)], s.x.numpy()
    xs, code = tagged[:, :3], tagged[:, 3]
    assert sorted(order) == list(range(len(x)))  # a permutation
    np.testing.assert_array_equal(xs[order != 5], x[order[order != 5]])
    np.testing.assert_array_equal(np.abs(code) - 1, order // scene["vertices"])  # the strand, exactly
    moving = (np.linalg.norm(x - scene["x_start"], axis=1) > 1e-6) & (scene["inv_mass"] > 0)
    moving[5] = scene["inv_mass"][5] > 0  # the NaN particle, parked FAR_AWAY, counts as moving (and finds no one)
    np.testing.assert_array_equal(code > 0, moving[order])
    assert np.all(xs[order == 5] == 1.0e5)
    start, end = s.start.numpy(), s.end.numpy()
    assert (end - start).sum() == len(x)
    cells = np.floor(xs / 0.008).astype(int) & (s.dim - 1)
    world = order // scene["per_world"]
    slot = ((world * s.dim + cells[:, 2]) * s.dim + cells[:, 1]) * s.dim + cells[:, 0]
    for k in np.flatnonzero(end > start)[:200]:
        assert np.all(slot[start[k]:end[k]] == k)


def test_bench_sim_runs_at_tiny_size_with_a_per_kernel_breakdown(tmp_path):
    import json
    import subprocess
    import sys

    from hairbot.assets import REPO_ROOT

    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "bench_sim.py"), "--strands", "60", "--vertices",
                          "16", "--steps", "2", "--from-step", "120", "--json", str(out)], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    row = json.loads(out.read_text())["rows"][0]
    assert row["steps_per_s"] > 0 and 0 < row["comb_in_hair_from_step"] < 120 and row["timed_from_step"] == 121
    assert 0.0 < row["moving_fraction"] <= 1.0
    assert 0.0 < row["query_fraction"] <= 1.0 and 0.0 <= row["gravity_fraction"] <= 1.0
    kernels = row["kernel_ms_per_step"]
    assert {"solve_strands", "integrate"} <= set(kernels) and all(ms >= 0.0 for ms in kernels.values())


def test_contact_spread_counts_moved_and_far_strands_like_brute_force():
    import sys

    from hairbot.assets import REPO_ROOT
    from hairbot.demos.sim_stroke import demo_hair, demo_stroke
    from hairbot.sim.rollout import tool_pose_at

    sys.path.insert(0, str(REPO_ROOT / "tools"))
    from contact_spread import spread

    demo = demo_hair("cpu-small", strands=80, vertices=16)
    hair = demo.positions
    solver = HairSolver(hair, scheduled(), twist_gap=demo.twist_gap, device="cpu")
    stroke = demo_stroke(solver.head)
    steps = int(stroke.duration_s / solver.config.dt) + 20  # on past the stroke's end: the comb leaves
    rows = spread(solver, stroke, steps=steps, every=steps // 2)
    assert [r["step"] for r in rows] == [steps // 2, steps // 2 * 2]
    last = rows[-1]
    # Brute force: every rest vertex against the comb's centre line segment at each step's pose so far.
    points = hair.reshape(-1, 3).astype(np.float64)
    to_line = np.full(len(points), np.inf)
    for k in range(steps + 1):
        tip, axis, active = tool_pose_at(stroke, k * solver.config.dt)
        if not active:
            break
        t = np.clip((points - tip) @ axis, 0.0, solver.config.tool_length)
        to_line = np.minimum(to_line, np.linalg.norm(points - tip - t[:, None] * axis, axis=1))
    to_path = to_line.reshape(hair.shape[:2]).min(axis=1)
    moved = checks.strand_displacement(solver.positions()[0], hair) > 0.002
    assert last["moved"] == moved.sum() > 0
    assert last["moved_far"] == (moved & (to_path > 0.05)).sum()
    assert last["near"] == (to_path < 0.01).sum() > 0
    assert last["gravity_strands"] == solver.gravity_flags()[0].sum()
    assert last["fastest_m_s"] == pytest.approx(np.linalg.norm(solver.get_state().velocities, axis=-1).max())
    largest = checks.strand_displacement(solver.positions()[0], hair).max()
    assert last["largest_displacement_m"] == pytest.approx(largest)


@pytest.mark.parametrize("radius, vertices", [(None, 12), (0.005, 40)])  # every vertex / every 4th in contact
def test_contact_workload_counts_match_brute_force_pairs(radius, vertices):
    import sys

    from hairbot.assets import REPO_ROOT
    from hairbot.sim import contacts

    sys.path.insert(0, str(REPO_ROOT / "tools"))
    from contact_workload import workload

    hair = spiky_hair(strands=80, vertices=vertices, length=0.08)
    solver = HairSolver(hair, scheduled(**({} if radius is None else {"particle_radius": radius})), device="cpu")
    strides = solver.contact_grid.strides.numpy()
    assert set(strides) == ({1} if radius is None else {4})
    comb_sweep(solver, hair, 12)  # the comb pushes strands into their neighbours
    stats = workload(solver)
    # Brute force over all pairs, from integrate()'s prediction.
    cfg, n = solver.config, solver.num_vertices
    h = cfg.substep_dt
    x = solver.x.numpy().astype(np.float64)
    free = (solver.inv_mass.numpy() > 0.0)[:, None]
    falling = np.repeat(solver.gravity_on.numpy(), n)[:, None]
    assert 0 < falling.sum() < len(x)
    pred = x + free * (solver.v.numpy() * cfg.damping + np.asarray(cfg.gravity) * h * falling) * h
    moving = np.linalg.norm(pred - x, axis=1) > 1e-6
    dist = np.linalg.norm(pred[:, None] - pred[None], axis=-1)
    start = np.linalg.norm(x[:, None] - x[None], axis=-1)
    strand = np.arange(len(x)) // n
    member = np.isin(np.arange(len(x)), contacts.strided_members(strides, n))
    moving &= member
    other = (strand[:, None] != strand[None]) & member[None]
    reach = 2.0 * cfg.particle_radius
    within = (dist < reach) & other
    touching = within & (dist < np.minimum(reach, start))
    assert stats["in_contact"] == member.sum()
    assert stats["moving"] == moving.sum() > 0
    assert stats["within_2r"]["mean"] == pytest.approx(within[moving].sum(axis=1).mean(), rel=1e-6)
    assert stats["contacts"]["mean"] == pytest.approx(touching[moving].sum(axis=1).mean(), rel=1e-6)
    assert stats["candidates"]["mean"] >= stats["within_2r"]["mean"]
