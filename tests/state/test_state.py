"""Volumetric hair state: grid geometry, file round trips, strands -> points -> voxels, and segment tracing."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch

from hairbot.errors import ConfigError, HairFileError
from hairbot.hair.styles import STYLE_NAMES, make_hairstyle
from hairbot.head import default_head
from hairbot.state import (
    GridConfig,
    HairState,
    SegmentConfig,
    canonical_sign,
    downsample_points,
    grid_to_points,
    orientation_from_unit_cube,
    orientation_to_unit_cube,
    sample_strand_points,
    strands_to_points,
    trace_point_segments,
    trace_segments,
    voxelize_points,
    voxelize_points_torch,
    voxelize_strands,
)

SMALL = GridConfig(shape=(24, 24, 32), voxel_m=0.005, origin_m=(-0.06, -0.06, -0.08))
"""A small box at the head centre, for hand-made hair."""
COARSE = GridConfig(shape=(32, 32, 64), voxel_m=0.01, origin_m=(-0.16, -0.18, -0.45))
"""The default box at 1 cm, for procedural hair."""


def iou(a: HairState, b: HairState) -> float:
    return float((a.occupancy & b.occupancy).sum() / (a.occupancy | b.occupancy).sum())


@pytest.fixture(scope="module")
def style() -> np.ndarray:
    """A procedural hairstyle at test size, [S, N, 3]."""
    return make_hairstyle("medium_side_part", num_strands=300, num_vertices=40, seed=0).positions


def comb(direction, count: int = 9, spacing: float = 0.008, length: float = 0.09, n: int = 30) -> np.ndarray:
    """Straight parallel strands along `direction`, laid out on a square lattice across it, centred at 0."""
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    e1 = np.cross(d, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    side = int(np.sqrt(count))
    offsets = [
        (i - (side - 1) / 2) * spacing * e1 + (j - (side - 1) / 2) * spacing * e2
        for i in range(side)
        for j in range(side)
    ]
    s = np.linspace(-length / 2, length / 2, n)
    return np.stack([o + s[:, None] * d for o in offsets]).astype(np.float32)


# ---------------------------------------------------------------------------------------------------------
# Grid.
def test_default_box_holds_the_head_with_room_for_hair():
    grid = GridConfig()
    lo, hi = default_head().bounds
    assert grid.shape == (64, 64, 128) and grid.voxel_m == 0.00525
    np.testing.assert_allclose(grid.upper_m, [0.168, 0.152, 0.172])
    assert np.all(lo - grid.origin_m > 0.05) and np.all(grid.upper_m - hi > 0.004)


@pytest.mark.parametrize("style", STYLE_NAMES)
def test_default_box_holds_every_procedural_hairstyle(style):
    positions = make_hairstyle(style, num_strands=300, num_vertices=40).positions.reshape(-1, 3)
    grid = GridConfig()
    assert (positions > grid.origin_m).all() and (positions < grid.upper_m).all()


def test_centres_and_world_to_index_agree():
    grid = SMALL
    centres = grid.centers()
    index, inside = grid.world_to_index(centres)
    assert inside.all()
    np.testing.assert_array_equal(index, np.stack(np.indices(grid.shape), -1))
    # A voxel's lower faces belong to it; a point just below the box is outside.
    corner = np.asarray(grid.origin_m) + np.array([3, 4, 5]) * grid.voxel_m + 1e-9
    assert grid.world_to_index(corner)[0].tolist() == [3, 4, 5]
    assert not grid.world_to_index(np.asarray(grid.origin_m) - 1e-6)[1]
    flat = grid.flat_index(index)
    np.testing.assert_array_equal(flat.ravel(), np.arange(grid.num_voxels))
    t_index, t_inside = grid.world_to_index(torch.tensor(centres))
    np.testing.assert_array_equal(t_index.numpy(), index)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"shape": (64, 0, 128)}, "shape"), ({"voxel_m": -1.0}, "voxel_m"), ({"origin_m": (0.0, np.nan, 0.0)}, "origin")],
)
def test_grid_config_rejects_bad_values(kwargs, word):
    with pytest.raises(ConfigError, match=word):
        GridConfig(**kwargs)


def test_canonical_sign_and_unit_cube_mapping():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(100, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    c = canonical_sign(v)
    np.testing.assert_array_equal(canonical_sign(-v), c)  # a line, not an arrow
    assert (c[:, 2] >= 0).all()
    enc = orientation_to_unit_cube(v)
    assert enc.min() >= 0 and enc.max() <= 1
    np.testing.assert_allclose(orientation_from_unit_cube(enc), c, atol=1e-6)
    np.testing.assert_allclose(orientation_from_unit_cube(torch.tensor(enc)).numpy(), c, atol=1e-6)
    ties = np.array([[1.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(canonical_sign(ties), [[-1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    # A state's paper encoding: (v + 1) / 2 where occupied, 0 elsewhere; decoding gives the state back.
    state = voxelize_points(np.zeros((1, 3)), np.array([[0.0, 0.6, -0.8]]), SMALL)
    enc = state.encoded_orientation()
    np.testing.assert_allclose(enc[state.occupancy], [[0.5, 0.2, 0.9]], atol=1e-6)
    assert enc[~state.occupancy].max() == 0.0
    np.testing.assert_allclose(orientation_from_unit_cube(enc, state.occupancy), state.orientation, atol=1e-6)


# ---------------------------------------------------------------------------------------------------------
# Files.
def test_save_load_round_trip_batched_and_torch(tmp_path, style):
    a = voxelize_strands(style, num_points=20_000, seed=0)
    b = voxelize_strands(style, num_points=20_000, seed=1)
    batch = HairState.stack([a, b]).to_torch()
    path = tmp_path / "deep" / "states.npz"
    batch.save(path)
    back = HairState.load(path, grid=GridConfig())
    assert back.batch_shape == (2,)
    np.testing.assert_array_equal(back.occupancy, np.stack([a.occupancy, b.occupancy]))
    np.testing.assert_array_equal(back.orientation, np.stack([a.orientation, b.orientation]))
    assert not list(path.parent.glob(".*tmp"))  # the temporary file is gone


def test_load_rejects_corrupt_and_mismatched_files(tmp_path, style):
    state = voxelize_strands(style, grid=SMALL, num_points=5_000)
    good = tmp_path / "s.npz"
    state.save(good)
    with pytest.raises(HairFileError, match="expected"):
        HairState.load(good, grid=GridConfig())  # another grid
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(HairFileError, match="readable"):
        HairState.load(truncated)
    with pytest.raises(HairFileError, match="no such"):
        HairState.load(tmp_path / "missing.npz")
    other = tmp_path / "other.npz"
    np.savez(other, positions=np.zeros((2, 3, 3)))
    with pytest.raises(HairFileError, match="HairState"):
        HairState.load(other)
    # Entries edited inside a valid zip: non-unit orientation, inconsistent count.
    with np.load(good) as z:
        data = {k: z[k] for k in z.files}
    for key, value, word in (
        ("orientation_occupied", data["orientation_occupied"] * 2, "unit"),
        ("orientation_occupied", data["orientation_occupied"][1:], "orientation_occupied"),
        ("occupancy", data["occupancy"].astype(np.uint8), "occupancy"),
    ):
        bad = tmp_path / f"bad_{word}.npz"
        np.savez(bad, **{**data, key: value})
        with pytest.raises(HairFileError, match=word):
            HairState.load(bad)
    assert zipfile.is_zipfile(good)


# ---------------------------------------------------------------------------------------------------------
# Strands -> points.
def test_strands_to_points_lie_on_segments_with_their_tangents():
    strand = np.array([[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.01, 0.0, 0.0], [0.01, 0.0035, 0.0]]])
    xyz, dirs = strands_to_points(strand, spacing_m=0.001)
    # 10 points on the first segment, none on the zero-length one, 4 on the 3.5 mm one.
    assert len(xyz) == 14
    np.testing.assert_allclose(xyz[:10, 0], (np.arange(10) + 0.5) * 0.001, atol=1e-7)
    np.testing.assert_allclose(dirs[:10], [[1, 0, 0]] * 10)
    np.testing.assert_allclose(xyz[10:, 1], (np.arange(4) + 0.5) * 0.0035 / 4, atol=1e-7)
    np.testing.assert_allclose(dirs[10:], [[0, 1, 0]] * 4)


def test_downsample_is_seeded_subset():
    rng = np.random.default_rng(1)
    xyz, dirs = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    a = downsample_points(xyz, dirs, 100, seed=3)
    b = downsample_points(xyz, dirs, 100, seed=3)
    c = downsample_points(xyz, dirs, 100, seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.array_equal(a[0], c[0])
    assert len(np.unique(a[0], axis=0)) == 100 and np.isin(a[0], xyz).all()
    assert downsample_points(xyz, dirs, 1000)[0] is xyz


def test_sampled_strand_points_equal_the_dense_cloud_down_sampled(style):
    """sample_strand_points builds only the kept points: the same values and order as densifying every point
    and down-sampling, for the same random stream; with no more points than asked for, all of them."""
    strands = np.array(style[:200])
    strands[3, 5] = strands[3, 4]  # a zero-length segment gives no points
    xyz, dirs = strands_to_points(strands)
    for count in (1, 1000, len(xyz), len(xyz) + 1):
        expected = downsample_points(xyz, dirs, count, np.random.default_rng([7, count]))
        got = sample_strand_points(strands, count, np.random.default_rng([7, count]))
        for e, g in zip(expected, got):
            assert e.dtype == g.dtype == np.float32
            np.testing.assert_array_equal(e, g)
    with pytest.raises(ConfigError, match="count"):
        sample_strand_points(strands, 0)


# ---------------------------------------------------------------------------------------------------------
# Voxelization.
def test_voxelize_points_voxelize_is_stable(style):
    state = voxelize_strands(style)  # the paper's pipeline: dense points -> 50K -> grid
    xyz, dirs = grid_to_points(state, count=None)
    again = voxelize_points(xyz, dirs)
    assert iou(state, again) > 0.95
    both = state.occupancy & again.occupancy
    cos = np.abs((state.orientation[both] * again.orientation[both]).sum(-1))
    assert cos.min() > 0.9999
    # Occupancy does not depend on how finely the strands are densified.
    fine = voxelize_strands(style, num_points=None, spacing_m=0.0005)
    coarse = voxelize_strands(style, num_points=None, spacing_m=0.001)
    assert iou(fine, coarse) > 0.95


def test_grid_to_points_gives_occupied_centres_with_their_orientation(style):
    state = voxelize_strands(style, grid=COARSE, num_points=20_000)
    xyz, dirs = grid_to_points(state, count=500, seed=0)
    assert len(xyz) == 500 and state.occupancy.sum() > 1000
    index, inside = COARSE.world_to_index(xyz)
    assert inside.all() and state.occupancy[tuple(index.T)].all()
    np.testing.assert_allclose(xyz, COARSE.centers()[tuple(index.T)], atol=1e-6)
    np.testing.assert_array_equal(dirs, state.orientation[tuple(index.T)])


@pytest.mark.parametrize("direction", [(0, 0, 1), (0.6, -0.3, 0.74), (1, 0, 0)])
def test_comb_orientation_is_parallel_and_sign_free(direction):
    strands = comb(direction)
    state = voxelize_strands(strands, grid=SMALL, num_points=None)
    d = np.asarray(direction) / np.linalg.norm(direction)
    cos = np.abs(state.orientation[state.occupancy] @ d)
    assert state.occupancy.sum() > 100 and cos.min() > 0.9999
    flipped = voxelize_strands(strands[:, ::-1], grid=SMALL, num_points=None)
    np.testing.assert_array_equal(flipped.occupancy, state.occupancy)
    np.testing.assert_allclose(flipped.orientation, state.orientation, atol=1e-6)


def test_orientation_is_the_structure_tensor_eigenvector_not_the_mean():
    # Tangents x, -x and y in one voxel: the raw mean points along y, the line average along x.
    centre = SMALL.centers()[5, 6, 7]
    xyz = np.tile(centre, (3, 1))
    dirs = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    for state in (voxelize_points(xyz, dirs, SMALL), voxelize_points_torch(xyz, dirs, SMALL).to_numpy()):
        assert state.occupancy.sum() == 1 and state.occupancy[5, 6, 7]
        np.testing.assert_allclose(np.abs(state.orientation[5, 6, 7]), [1, 0, 0], atol=1e-12)


def test_numpy_and_torch_voxelization_agree_batched_and_unbatched(style):
    clouds = []
    for seed in range(3):
        xyz, dirs = strands_to_points(style)
        clouds.append(downsample_points(xyz, dirs, 8000 + 1000 * seed, seed=seed))
    reference = [voxelize_points(x, d) for x, d in clouds]
    size = max(len(x) for x, _ in clouds)
    xyz = torch.zeros(3, size, 3)
    dirs = torch.ones(3, size, 3)
    valid = torch.zeros(3, size, dtype=torch.bool)
    for i, (x, d) in enumerate(clouds):
        xyz[i, : len(x)], dirs[i, : len(x)], valid[i, : len(x)] = torch.tensor(x), torch.tensor(d), True
    batched = voxelize_points_torch(xyz, dirs, valid=valid)
    assert batched.batch_shape == (3,)
    for i, ref in enumerate(reference):
        single = voxelize_points_torch(*map(torch.tensor, clouds[i]))
        for state in (single, batched[i]):
            np.testing.assert_array_equal(state.occupancy.numpy(), ref.occupancy)
            np.testing.assert_allclose(state.orientation.numpy(), ref.orientation, atol=1e-5)


def test_voxelize_rejects_zero_directions():
    with pytest.raises(ConfigError, match="non-zero"):
        voxelize_points(np.zeros((2, 3)), np.zeros((2, 3)), SMALL)


# ---------------------------------------------------------------------------------------------------------
# Segments.
def _edge_turns_deg(vertices: np.ndarray) -> np.ndarray:
    e = np.diff(vertices, axis=0)
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((e[1:] * e[:-1]).sum(-1), -1, 1)))


@pytest.mark.parametrize("direction", [(0, 0, 1), (0.6, -0.3, 0.74)])
def test_segments_of_parallel_strands_are_straight_and_aligned(direction):
    d = np.asarray(direction) / np.linalg.norm(direction)
    strands = comb(direction, count=16, spacing=0.006, length=0.12)
    state = voxelize_strands(strands, grid=SMALL, num_points=None)
    config = SegmentConfig(num_seeds=64, step_m=0.005, max_steps=4)
    for segments in (trace_segments(state, config), trace_point_segments(*strands_to_points(strands, 0.002), config)):
        lines = segments.to_polylines()
        assert len(lines) == 64
        full = [p for p in lines if len(p) == config.num_vertices]
        assert len(full) > 32  # most seeds trace the whole 4 cm
        for p in lines:
            if len(p) < 2:
                continue
            chord = p[-1] - p[0]
            assert abs(chord @ d) / np.linalg.norm(chord) > 0.995  # aligned with the strands
            off = (p - p[0]) - np.outer((p - p[0]) @ d, d)
            assert np.abs(np.linalg.norm(off, axis=-1)).max() < 0.0015  # straight (within 1.5 mm of a line)
            np.testing.assert_allclose(np.linalg.norm(np.diff(p, axis=0), axis=-1), config.step_m, rtol=1e-4)


def test_segments_obey_the_turn_and_occupancy_limits(style):
    state = voxelize_strands(style)
    config = SegmentConfig(num_seeds=200, max_turn_deg=25.0)
    segments = trace_segments(state, config)
    occupied = state.grid.centers()[state.occupancy]
    from scipy.spatial import cKDTree

    tree = cKDTree(occupied)
    for p in segments.to_polylines():
        if len(p) > 2:
            assert _edge_turns_deg(p).max() <= 25.0 + 1e-3
        # Every vertex has an occupied voxel among its 8 nearest centres (within one voxel on every axis).
        near = tree.query(p, k=1, p=np.inf)[0]
        assert near.max() < state.grid.voxel_m * (1 + 1e-5)


def test_segments_stop_at_a_sharp_corner():
    # An L of voxels: a run along x, then a run along z from its end.
    occ = np.zeros(SMALL.shape, dtype=bool)
    ori = np.zeros(SMALL.shape + (3,), dtype=np.float32)
    occ[2:14, 10, 5] = True
    ori[2:14, 10, 5] = [1, 0, 0]
    occ[14, 10, 5:25] = True
    ori[14, 10, 5:25] = [0, 0, 1]
    state = HairState(occupancy=occ, orientation=ori, grid=SMALL)
    segments = trace_segments(state, SegmentConfig(num_seeds=40, max_steps=20, max_turn_deg=30.0))
    for p in segments.to_polylines():
        if len(p) > 2:
            assert _edge_turns_deg(p).max() <= 30.0
        spread = p.max(0) - p.min(0)
        assert min(spread[0], spread[2]) <= SMALL.voxel_m + 1e-6  # never on both arms


def test_segments_batched_equal_unbatched(style):
    a = voxelize_strands(style, seed=0)
    b = voxelize_strands(style, seed=1)
    config = SegmentConfig(num_seeds=50)
    batched = trace_segments(HairState.stack([a, b]).to_torch(), config)
    for i, state in enumerate((a, b)):
        single = trace_segments(state, config)
        torch.testing.assert_close(batched.vertices[i], single.vertices)
        torch.testing.assert_close(batched.valid[i], single.valid)
    # The same seed keys for both states: voxels occupied in both give shared seeds.
    seeds = [set(map(tuple, batched.vertices[i, :, config.max_steps].numpy().round(6).tolist())) for i in (0, 1)]
    assert len(seeds[0] & seeds[1]) > 0.3 * config.num_seeds


@pytest.mark.cuda
def test_cuda_matches_cpu(style):
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA device")
    xyz, dirs = downsample_points(*strands_to_points(style), 20_000)
    cpu = voxelize_points_torch(xyz, dirs)
    gpu = voxelize_points_torch(xyz, dirs, device="cuda")
    np.testing.assert_array_equal(gpu.occupancy.cpu().numpy(), cpu.occupancy.numpy())
    np.testing.assert_allclose(gpu.orientation.cpu().numpy(), cpu.orientation.numpy(), atol=1e-5)
    config = SegmentConfig(num_seeds=64)
    a, b = trace_segments(cpu, config), trace_segments(gpu, config)
    assert torch.equal(a.valid, b.valid.cpu())
    torch.testing.assert_close(b.vertices.cpu(), a.vertices, atol=1e-5, rtol=0)


def test_closed_form_principal_axis_matches_lapack_and_handles_degenerate_tensors():
    from hairbot.state.voxelize import principal_axis

    rng = np.random.default_rng(3)
    for points in (1, 2, 3, 7):
        t = rng.normal(size=(5000, points, 3))
        t /= np.linalg.norm(t, axis=-1, keepdims=True)
        tensor = np.einsum("uki,ukj->uij", t, t)
        w, v = np.linalg.eigh(tensor)
        got = principal_axis(torch.from_numpy(tensor)).numpy()
        separated = (w[:, 2] - w[:, 1]) > 1e-6 * w[:, 2]
        np.testing.assert_allclose(np.abs((got * v[..., -1]).sum(-1))[separated], 1.0, atol=1e-12)
    # top pair equal: any unit vector of the xy plane; isotropic: any unit vector
    flat = principal_axis(torch.from_numpy(np.stack([np.diag([2.0, 2.0, 0.5]), np.eye(3)])))
    assert abs(flat[0, 2].item()) < 1e-12 and abs(flat[0].norm().item() - 1.0) < 1e-12
    assert abs(flat[1].norm().item() - 1.0) < 1e-12
