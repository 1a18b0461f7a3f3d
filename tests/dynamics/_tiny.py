"""Seeded inputs on the "tiny" dynamics preset's 8 x 8 x 16 grid, shared by the learned-model tests, and a
fixture running torch on one thread (on two shared cores, two threads per process oversubscribe them and make
these small convolutions tens of times slower)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.state import HairState, canonical_sign

TINY = DynamicsModelConfig.preset("tiny")
"""The tiny preset: 8 x 8 x 16 voxels, D1 8, D2 16, K 4."""


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Torch on one thread for the test, restored after (import it into a test module to use it)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def tiny_config(**controlnet) -> DynamicsModelConfig:
    """The tiny preset with ControlNetConfig fields replaced."""
    return dataclasses.replace(TINY, controlnet=dataclasses.replace(TINY.controlnet, **controlnet)).validate()


def tiny_states(batch: int = 2, seed: int = 0, config: DynamicsModelConfig = TINY) -> HairState:
    """A batch of random states: 25 % of voxels occupied, random canonical unit orientations there."""
    g = torch.Generator().manual_seed(seed)
    shape = (batch, *config.grid.shape)
    occ = torch.rand(shape, generator=g) < 0.25
    ori = torch.randn(*shape, 3, generator=g)
    ori = canonical_sign(ori / ori.norm(dim=-1, keepdim=True))
    return HairState(occupancy=occ, orientation=torch.where(occ[..., None], ori, 0.0), grid=config.grid)


def tiny_motion_map(batch: int = 2, seed: int = 1, config: DynamicsModelConfig = TINY) -> torch.Tensor:
    """A random motion map [B, X, Y, Z, K, 2] (distance in [0, 1], validity 0/1)."""
    g = torch.Generator().manual_seed(seed)
    shape = (batch, *config.grid.shape, config.motion.num_poses)
    valid = (torch.rand(shape, generator=g) < 0.3).float()
    return torch.stack([torch.rand(shape, generator=g) * valid, valid], dim=-1)


def tiny_poses(batch: int = 2, seed: int = 2, config: DynamicsModelConfig = TINY) -> tuple[torch.Tensor, torch.Tensor]:
    """Key tool poses (tips [B, K, 3] m inside the tiny grid, unit axes [B, K, 3] roughly upward)."""
    g = torch.Generator().manual_seed(seed)
    k = config.motion.num_poses
    tips = torch.tensor(config.grid.origin_m) + torch.rand(batch, k, 3, generator=g) * torch.tensor(
        config.grid.upper_m - config.grid.origin_m, dtype=torch.float32
    )
    axes = torch.randn(batch, k, 3, generator=g) * 0.3 + torch.tensor([0.0, 0.0, 1.0])
    return tips.float(), axes / axes.norm(dim=-1, keepdim=True)
