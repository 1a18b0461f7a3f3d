"""The 3D VQ-VAE-2 autoencoder on the tiny preset: shapes at every level, unit sign-canonical orientations,
the single-level ablation, states out, grid checks, and a few optimiser steps lowering the reconstruction loss."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from hairbot.dynamics.autoencoder import HairAutoencoder, state_inputs
from hairbot.errors import ConfigError
from hairbot.state import GridConfig, HairState, canonical_sign
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_states  # noqa: F401


def test_shapes_and_unit_canonical_orientation():
    torch.manual_seed(0)
    ae = HairAutoencoder(TINY.autoencoder)
    states = tiny_states(3)
    latents = ae.encode(states)
    assert latents.bottom.shape == (3, 8, 4, 4, 8) and latents.top.shape == (3, 16, 2, 2, 4)
    q = ae.quantize(latents)
    assert q.bottom.quantized.shape == (3, 4, 4, 4, 8) and q.top.quantized.shape == (3, 4, 2, 2, 4)
    assert q.bottom.codes.shape == (3, 4, 4, 8) and q.top.codes.shape == (3, 2, 2, 4)
    out, losses = ae(states)
    assert out.occupancy_logits.shape == (3, 8, 8, 16) and out.orientation.shape == (3, 8, 8, 16, 3)
    torch.testing.assert_close(out.orientation.norm(dim=-1), torch.ones(3, 8, 8, 16))
    assert torch.equal(canonical_sign(out.orientation), out.orientation)
    assert {"focal", "dice", "orientation", "commitment", "total"} <= set(losses)
    state = ae.to_state(out, threshold=0.5)
    assert isinstance(state, HairState) and state.grid == TINY.grid and state.batch_shape == (3,)
    norms = state.orientation[state.occupancy].norm(dim=-1)
    torch.testing.assert_close(norms, torch.ones_like(norms))
    assert float(state.orientation[~state.occupancy].abs().sum()) == 0.0


def test_single_level_ablation_has_no_top_level():
    config = dataclasses.replace(TINY.autoencoder, hierarchical=False).validate()
    ae = HairAutoencoder(config)
    latents = ae.encode(tiny_states(2))
    assert latents.top is None and not hasattr(ae, "encoder_top")
    out, losses = ae(tiny_states(2))
    assert out.occupancy_logits.shape == (2, 8, 8, 16) and len(ae.quantizers) == 1
    two_level = HairAutoencoder(TINY.autoencoder)
    assert sum(p.numel() for p in ae.parameters()) < sum(p.numel() for p in two_level.parameters())


def test_inputs_are_occupancy_then_orientation_and_the_grid_is_checked():
    states = tiny_states(2)
    x = state_inputs(states)
    assert x.shape == (2, 4, 8, 8, 16)
    assert torch.equal(x[:, 0] > 0.5, states.occupancy)
    assert torch.equal(x[:, 1:].movedim(1, -1), states.orientation)
    ae = HairAutoencoder(TINY.autoencoder)
    other = GridConfig(shape=(8, 8, 16), voxel_m=0.05, origin_m=(-0.16, -0.16, -0.5))
    wrong = HairState(occupancy=states.occupancy, orientation=states.orientation, grid=other)
    with pytest.raises(ConfigError, match="grid"):
        ae(wrong)
    with pytest.raises(ConfigError, match=r"expected input \[B, 4, 8, 8, 16\]"):
        ae(torch.zeros(1, 4, 8, 8, 8))


def test_a_few_optimiser_steps_lower_the_reconstruction_loss():
    torch.manual_seed(0)
    ae = HairAutoencoder(TINY.autoencoder).train()
    s = tiny_states(2, seed=3)
    combed = torch.where(s.occupancy[..., None], torch.tensor([0.0, 0.0, 1.0]), 0.0)  # hanging hair
    x = state_inputs(HairState(occupancy=s.occupancy, orientation=combed, grid=s.grid))
    optimiser = torch.optim.Adam(ae.parameters(), lr=1e-2)
    history = []
    for _ in range(15):
        _, losses = ae(x)
        optimiser.zero_grad()
        losses["total"].backward()
        optimiser.step()
        history.append(float(losses["total"].detach()))
    assert history[-1] < 0.7 * history[0], history
