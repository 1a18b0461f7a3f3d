"""Motion maps: hand-computed distances, the exact contact cylinder, the dense reference, batching."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot.state import (
    GridConfig,
    MotionConfig,
    distance_to_tool_path,
    key_poses,
    motion_map,
    motion_map_from_poses,
)
from hairbot.stroke import Stroke
from tests._reference_metrics import motion_map as reference_motion_map

# Binary-exact sizes (voxel 2^-7 m), so a voxel exactly 3 voxels from the line tests the boundary exactly.
VOXEL = 2.0**-7
GRID = GridConfig(shape=(24, 16, 20), voxel_m=VOXEL, origin_m=(-12 * VOXEL, -8 * VOXEL, -10 * VOXEL))


def centre(i: int, j: int, k: int) -> np.ndarray:
    return np.asarray(GRID.origin_m) + (np.array([i, j, k]) + 0.5) * VOXEL


def test_key_poses_are_uniform_in_time():
    stroke = Stroke(
        tips=np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0.3, 0]]), axes=np.tile([0, 0, 1.0], (3, 1)), duration_s=2.0
    )
    tips, axes = key_poses(stroke, 5)
    # Arc length 0.4 m: poses every 0.1 m of path.
    np.testing.assert_allclose(tips, [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0.1, 0.2, 0], [0.1, 0.3, 0]], atol=1e-12)
    np.testing.assert_allclose(axes, np.tile([0, 0, 1.0], (5, 1)))


def test_hand_computed_distances_and_the_exact_cylinder():
    config = MotionConfig(num_poses=1, tool_length_m=10 * VOXEL)
    tip = centre(4, 8, 10)  # the tool runs along +x from voxel (4, 8, 10) to voxel (14, 8, 10)
    out = motion_map_from_poses(torch.tensor(tip[None, None]), torch.tensor([[[1.0, 0, 0]]]), GRID, config)
    dist, valid = out[0, ..., 0, 0].numpy(), out[0, ..., 0, 1].numpy()
    cases = {
        (4, 8, 10): (True, 0.0),  # on the line, at the tip
        (14, 8, 10): (True, 0.0),  # on the line, at the flange end
        (9, 11, 10): (True, 1.0),  # exactly 3 voxels off: on the wall, kept
        (9, 8, 7): (True, 1.0),
        (9, 10, 12): (True, np.sqrt(8) / 3),  # 2.83 voxels
        (9, 11, 11): (False, 0.0),  # sqrt(10) = 3.16 voxels: outside
        (9, 9, 10): (True, 1 / 3),
        (3, 8, 10): (False, 0.0),  # behind the tip
        (15, 8, 10): (False, 0.0),  # past the flange end
    }
    for index, (ok, d) in cases.items():
        assert bool(valid[index]) == ok, index
        assert dist[index] == pytest.approx(d, abs=1e-6), index
    # The valid set is exactly the cylinder: 11 slices of the lattice disc of radius 3 (29 voxels).
    assert valid.sum() == 11 * 29
    assert dist[valid == 0].max() == 0.0 and dist.max() == pytest.approx(1.0)


def test_matches_dense_reference_on_random_poses():
    rng = np.random.default_rng(0)
    grid = GridConfig(shape=(20, 18, 30), voxel_m=0.006, origin_m=(-0.06, -0.054, -0.09))
    config = MotionConfig(num_poses=4, tool_length_m=0.12)
    tips = rng.uniform(-0.05, 0.05, size=(2, 4, 3))
    axes = rng.normal(size=(2, 4, 3))
    out = motion_map_from_poses(torch.tensor(tips), torch.tensor(axes), grid, config).numpy()
    for b in range(2):
        ref = reference_motion_map(grid.centers(), tips[b], axes[b], 0.12, 0.006, 3.0)
        np.testing.assert_array_equal(out[b, ..., 1], ref[..., 1])
        np.testing.assert_allclose(out[b, ..., 0], ref[..., 0], atol=1e-5)
    assert out[..., 1].sum() > 500  # the poses do reach into the grid


def test_stroke_api_batches_and_matches_poses():
    tips = np.stack([np.linspace(-0.04, 0.04, 6), np.zeros(6), np.linspace(0.03, -0.02, 6)], 1)
    strokes = [
        Stroke.from_tips(tips, np.tile([0.0, -1.0, 0.4], (6, 1))),
        Stroke.from_tips(tips[::-1] * 0.5, np.tile([1.0, 0.0, 0.0], (6, 1))),
    ]
    config = MotionConfig(num_poses=8, tool_length_m=0.06)
    grid = GridConfig(shape=(20, 20, 24), voxel_m=0.005, origin_m=(-0.05, -0.05, -0.06))
    batch = motion_map(strokes, grid, config)
    assert batch.shape == (2, 20, 20, 24, 8, 2)
    for b, stroke in enumerate(strokes):
        single = motion_map(stroke, grid, config)
        torch.testing.assert_close(batch[b], single)
        t, a = key_poses(stroke, 8)
        torch.testing.assert_close(
            motion_map_from_poses(torch.tensor(t[None]), torch.tensor(a[None]), grid, config)[0], single
        )
    half = motion_map(strokes, grid, config, dtype=torch.float16)
    torch.testing.assert_close(half.float(), batch, atol=1e-3, rtol=1e-3)


def test_distance_to_tool_path():
    stroke = Stroke(tips=np.array([[0.0, 0, 0], [0.1, 0, 0]]), axes=np.tile([0, 0, 1.0], (2, 1)), duration_s=1.0)
    points = np.array([[0.05, 0.02, 0.08], [0.05, 0.0, 0.2], [-0.03, 0.0, 0.0], [0.05, 0.0, -0.01]])
    # Swept region: x in [0, 0.1], y = 0, z in [0, 0.16].
    np.testing.assert_allclose(distance_to_tool_path(points, stroke, num_poses=11), [0.02, 0.04, 0.03, 0.01])


def test_distance_to_tool_path_matches_point_segment_distances_over_many_chunks():
    """The expanded (matrix-product) form against plain point-to-segment distances, pose by pose, for more
    points than one chunk holds and points right on the centre line (where the expansion cancels)."""
    rng = np.random.default_rng(3)
    stroke = Stroke(tips=rng.uniform(-0.1, 0.1, (6, 3)), axes=np.tile([0.0, 0.6, 0.8], (6, 1)), duration_s=1.0)
    tips, axes = key_poses(stroke, 64)
    seg = axes * 0.16
    on_line = tips[rng.integers(0, 64, 500)] + rng.uniform(0, 1, (500, 1)) * seg[0]
    points = np.concatenate([rng.uniform(-0.3, 0.3, (20_000, 3)), on_line])
    reference = np.full(len(points), np.inf)
    for a, s in zip(tips, seg):
        t = np.clip((points - a) @ s / (s @ s), 0.0, 1.0)
        reference = np.minimum(reference, np.linalg.norm(points - a - t[:, None] * s, axis=1))
    d = distance_to_tool_path(points, stroke, num_poses=64, tool_length_m=0.16)
    np.testing.assert_allclose(d, reference, rtol=1e-9, atol=1e-7)  # 0.1 um: far below any filter's scale


def test_config_validation():
    with pytest.raises(Exception, match="contact_radius_voxels"):
        MotionConfig(contact_radius_voxels=0.0)
    with pytest.raises(Exception, match=r"\[B, K, 3\]"):
        motion_map_from_poses(torch.zeros(4, 3), torch.ones(4, 3), GRID)


@pytest.mark.cuda
def test_cuda_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA device")
    rng = np.random.default_rng(1)
    tips = torch.tensor(rng.uniform(-0.08, 0.08, size=(6, 16, 3)), dtype=torch.float32)
    axes = torch.tensor(rng.normal(size=(6, 16, 3)), dtype=torch.float32)
    cpu = motion_map_from_poses(tips, axes)
    gpu = motion_map_from_poses(tips.cuda(), axes.cuda())
    torch.testing.assert_close(gpu.cpu(), cpu, atol=1e-5, rtol=0)
    rng_points = rng.uniform(-0.3, 0.3, (5_000, 3))
    stroke = Stroke(tips=rng.uniform(-0.1, 0.1, (6, 3)), axes=np.tile([0.0, 0.6, 0.8], (6, 1)), duration_s=1.0)
    np.testing.assert_allclose(
        distance_to_tool_path(rng_points, stroke, device="cuda"),
        distance_to_tool_path(rng_points, stroke),
        rtol=0,
        atol=1e-12,
    )
