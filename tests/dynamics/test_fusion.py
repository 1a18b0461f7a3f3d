"""The voxel-aligned neighbourhood cross-attention: local (a voxel's output ignores motion features outside its
window, the grid's edges included), and with a 1-voxel window it reduces to the motion value at the voxel."""

from __future__ import annotations

import torch

from hairbot.dynamics.fusion import VoxelCrossAttention
from tests.dynamics._tiny import one_torch_thread  # noqa: F401


def test_output_depends_on_the_window_only():
    torch.manual_seed(0)
    fuse = VoxelCrossAttention(channels=8, heads=2, window=3)
    state, motion = torch.randn(1, 8, 6, 6, 6), torch.randn(1, 8, 6, 6, 6)
    # GroupNorm normalises over the whole volume: fix its statistics by changing only far voxels' features in a
    # way that keeps their mean and variance (a permutation among far voxels).
    far = motion.clone()
    far[:, :, 4:, 4:, 4:] = far[:, :, 4:, 4:, 4:].flip(2)
    out, moved = fuse(state, motion), fuse(state, far)
    torch.testing.assert_close(out[:, :, :3, :3, :3], moved[:, :, :3, :3, :3])  # windows reach index 3 at most
    assert not torch.allclose(out[:, :, 4:, 4:, 4:], moved[:, :, 4:, 4:, 4:])
    assert torch.isfinite(out).all()  # corner voxels: out-of-grid offsets masked, never all of them


def test_a_one_voxel_window_passes_the_motion_value_through():
    torch.manual_seed(0)
    fuse = VoxelCrossAttention(channels=4, heads=1, window=1)
    state, motion = torch.randn(2, 4, 3, 3, 3), torch.randn(2, 4, 3, 3, 3)
    expected = fuse.out(fuse.value(fuse.norm_motion(motion))) + motion
    torch.testing.assert_close(fuse(state, motion), expected)
    torch.testing.assert_close(fuse(torch.randn_like(state), motion), expected)  # one key: the query is moot
