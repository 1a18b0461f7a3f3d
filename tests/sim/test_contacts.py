"""Inter-strand contacts: every pair and correction of brute force, the strided contact particles, the contact grid."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.sim import HairSolver, SolverOptions
from tests.sim.helpers import (
    run,
    scheduled,
    spiky_hair,
)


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
    return {
        "x": np.tile(x, (worlds, 1)) + shift,
        "x_start": np.tile(x_start, (worlds, 1)) + shift,
        "inv_mass": np.tile(inv_mass, worlds),
        "radius": radius,
        "friction": 0.1,
        "strands": strands,
        "vertices": vertices,
        "per_world": n,
        "worlds": worlds,
    }


def inter_strand_corrections(
    scene: dict, device: str, threads: int, cells_per_reach: int = 1, stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """One inter-strand contact pass of the solver's kernels over a scene: (summed corrections, counts)."""
    import warp as wp

    from hairbot.sim import contacts

    arr = lambda a, dt=wp.vec3: wp.array(a, dtype=dt, device=device)  # noqa: E731
    x, inv_mass = arr(scene["x"]), arr(scene["inv_mass"], float)
    grid = contacts.ContactGrid(
        scene["worlds"],
        scene["strands"],
        scene["vertices"],
        scene["radius"],
        wp.get_device(device),
        cells_per_reach,
        np.full(scene["worlds"] * scene["strands"], stride, np.int32),
    )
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
    wp.launch(
        contacts.apply_contact_deltas,
        len(x),
        device="cpu",
        inputs=[
            out,
            arr(inv_mass, float),
            arr(delta_in_slots),
            arr(count_in_slots, float),
            arr(slots, int),
            0.5,
            arr(strides, int),
            awake,
            vertices,
        ],
    )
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
        solver = HairSolver(
            pair, scheduled(gravity_mode="off", particle_radius=0.005, contact_spacing=spacing), device="cpu"
        )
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
    grid.build(
        *(
            wp.array(a, dtype=dt, device="cpu")
            for a, dt in ((x, wp.vec3), (scene["x_start"], wp.vec3), (scene["inv_mass"], float))
        )
    )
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
        assert np.all(slot[start[k] : end[k]] == k)
