"""The motion path (ControlNet model and V-FiLM) on the tiny preset: at initialisation the output is the
autoencoder's reconstruction exactly; the copies start from the state encoders; after an optimiser step on the
dynamics loss the frozen autoencoder and its codebooks are bit-unchanged while the motion path moved."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from hairbot.dynamics.autoencoder import HairAutoencoder, state_inputs
from hairbot.dynamics.controlnet import ControlNetDynamics
from hairbot.dynamics.editing import motion_inputs
from hairbot.dynamics.weights import build_model
from hairbot.errors import ConfigError
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_config, tiny_motion_map, tiny_states  # noqa: F401

CONDITIONINGS = ("controlnet", "film")


def pretrained() -> HairAutoencoder:
    """A tiny autoencoder after one training pass (codebooks initialised from data), then in eval mode."""
    torch.manual_seed(0)
    ae = HairAutoencoder(TINY.autoencoder).train()
    ae(tiny_states(4, seed=5))
    return ae.eval()


@pytest.mark.parametrize("conditioning", CONDITIONINGS)
def test_untrained_motion_path_reproduces_the_autoencoder_exactly(conditioning):
    ae = pretrained()
    model = build_model(tiny_config(conditioning=conditioning), ae).freeze_pretrained().eval()
    states = tiny_states(2, seed=7)
    out, losses = model(states, tiny_motion_map(2))
    reference = ae.decode(ae.quantize(ae.encode(states)))
    assert torch.equal(out.occupancy_logits, reference.occupancy_logits)
    assert torch.equal(out.orientation, reference.orientation)
    assert set(losses) == {"commitment"}


def test_the_copies_start_from_the_state_encoders():
    ae = pretrained()
    model = ControlNetDynamics(TINY, ae)
    first, copied = ae.encoder_bottom.first, model.control_bottom.first
    assert copied.in_channels == 4 + TINY.controlnet.motion_channels
    assert torch.equal(copied.weight[:, :4], first.weight) and torch.equal(copied.bias, first.bias)
    assert float(copied.weight.detach()[:, 4:].abs().sum()) == 0.0
    for a, b in zip(ae.encoder_top.parameters(), model.control_top.parameters()):
        assert torch.equal(a, b) and a.data_ptr() != b.data_ptr()
    # so the control features equal the state features before training
    x = state_inputs(tiny_states(2))
    m0 = model.motion_encoder(motion_inputs(tiny_motion_map(2)))
    torch.testing.assert_close(model.control_bottom(torch.cat([x, m0], 1)), ae.encoder_bottom(x))


@pytest.mark.parametrize("conditioning", CONDITIONINGS)
def test_a_training_step_moves_the_motion_path_only(conditioning):
    ae = pretrained()
    model = build_model(tiny_config(conditioning=conditioning), ae).freeze_pretrained().train()
    assert not ae.training and all(not q.will_update for q in ae.quantizers)
    frozen = {k: v.clone() for k, v in ae.state_dict().items()}
    motion_path = {k: v.clone() for k, v in model.state_dict().items() if not k.startswith("autoencoder.")}
    assert all(not p.requires_grad for p in ae.parameters())
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-2)  # all of them: frozen ones get no gradient
    for _ in range(2):  # the second step reaches the layers behind the zero-initialised ones
        _, losses = model(tiny_states(2, seed=7), tiny_motion_map(2), target=tiny_states(2, seed=8))
        optimiser.zero_grad()
        losses["total"].backward()
        optimiser.step()
    assert all(torch.equal(frozen[k], v) for k, v in ae.state_dict().items()), "the frozen autoencoder moved"
    changed = [k for k, v in model.state_dict().items() if k in motion_path and not torch.equal(motion_path[k], v)]
    assert changed, "the motion path did not move"
    zero_layers = ("zero_bottom", "zero_top") if conditioning == "controlnet" else ("film_bottom", "film_top")
    assert all(any(k.startswith(z) for k in changed) for z in zero_layers)


def test_single_level_controlnet_and_input_checks():
    config = dataclasses.replace(TINY, autoencoder=dataclasses.replace(TINY.autoencoder, hierarchical=False))
    model = ControlNetDynamics(config.validate()).freeze_pretrained().eval()
    out, _ = model(tiny_states(2), tiny_motion_map(2))
    assert out.occupancy_logits.shape == (2, 8, 8, 16) and not hasattr(model, "control_top")
    with pytest.raises(ConfigError, match=r"expected a motion map \[B, 8, 8, 16, 4, 2\]"):
        model(tiny_states(2), torch.zeros(2, 8, 8, 16, 3, 2))
    with pytest.raises(ConfigError, match="2 states but 1 motion maps"):
        model(tiny_states(2), tiny_motion_map(1))
    with pytest.raises(ConfigError, match="autoencoder's config differs"):
        ControlNetDynamics(TINY, HairAutoencoder(config.autoencoder))
