"""Residual decoding (`ControlNetConfig.output = "residual"`): an edit that changes nothing predicts the current
state exactly; the occupancy follows the formula; orientations are compared as lines, not vectors."""

from __future__ import annotations

import torch

from hairbot.dynamics.autoencoder import StateOutput, state_inputs
from hairbot.dynamics.residual import PROBABILITY_EPS, residual_output
from hairbot.dynamics.weights import build_model
from hairbot.state.grid import canonical_sign
from tests.dynamics._tiny import one_torch_thread, tiny_config, tiny_motion_map, tiny_states  # noqa: F401
from tests.dynamics.test_controlnet import pretrained


def _unit(v: torch.Tensor) -> torch.Tensor:
    return canonical_sign(v / v.norm(dim=-1, keepdim=True))


def _random_output(shape: tuple[int, ...], seed: int) -> StateOutput:
    g = torch.Generator().manual_seed(seed)
    return StateOutput(
        occupancy_logits=3 * torch.randn(shape, generator=g), orientation=_unit(torch.randn(*shape, 3, generator=g))
    )


def test_an_edit_that_changes_nothing_predicts_the_current_state():
    states = tiny_states(2, seed=3)
    x = state_inputs(states)
    base = _random_output(tuple(states.occupancy.shape), seed=1)
    out = residual_output(x, base, base)
    occupied = states.occupancy.bool()
    assert torch.equal(out.occupancy_logits > 0, occupied)
    assert torch.allclose(torch.sigmoid(out.occupancy_logits[occupied]), torch.tensor(1 - PROBABILITY_EPS))
    assert torch.allclose(out.orientation[occupied], states.orientation[occupied].float(), atol=1e-6)


def test_occupancy_is_the_current_state_plus_the_edits_change_of_probability():
    states = tiny_states(2, seed=4)
    x = state_inputs(states)
    shape = tuple(states.occupancy.shape)
    base, edit = _random_output(shape, seed=2), _random_output(shape, seed=5)
    out = residual_output(x, base, edit)
    expected = states.occupancy.float() + torch.sigmoid(edit.occupancy_logits) - torch.sigmoid(base.occupancy_logits)
    expected = expected.clamp(PROBABILITY_EPS, 1 - PROBABILITY_EPS)
    assert torch.allclose(torch.sigmoid(out.occupancy_logits), expected, atol=1e-5)
    empty = ~states.occupancy.bool()
    assert torch.equal(out.orientation[empty], edit.orientation[empty])  # new hair takes the edit's direction


def test_a_flip_of_sign_convention_is_no_change_of_orientation():
    """base and edit are the same line on either side of the canonical plane z = 0: no change."""
    current = torch.tensor([[0.0, 1.0, 0.0]])  # one occupied voxel, pointing along y
    x = torch.cat([torch.ones(1, 1), current], dim=1).reshape(1, 4, 1, 1, 1)
    line = torch.tensor([1.0, 0.0, 0.01]) / torch.tensor([1.0, 0.0, 0.01]).norm()
    flipped = canonical_sign(-line + torch.tensor([0.0, 0.0, 0.02]))  # the same line, sign flipped by the rule
    base = StateOutput(occupancy_logits=torch.zeros(1, 1, 1, 1), orientation=line.reshape(1, 1, 1, 1, 3))
    edit = StateOutput(occupancy_logits=torch.zeros(1, 1, 1, 1), orientation=flipped.reshape(1, 1, 1, 1, 3))
    out = residual_output(x, base, edit)
    assert torch.allclose(out.orientation.reshape(3).abs(), current.reshape(3), atol=0.03)


def test_an_untrained_residual_model_is_the_identity():
    model = build_model(tiny_config(output="residual"), pretrained()).freeze_pretrained().eval()
    states = tiny_states(2, seed=7)
    with torch.no_grad():
        out, _ = model(states, tiny_motion_map(2))
    occupied = states.occupancy.bool()
    assert torch.equal(out.occupancy_logits > 0, occupied)
    assert torch.allclose(out.orientation[occupied], states.orientation[occupied].float(), atol=1e-5)


def test_a_batch_of_one_repeated_state_is_reconstructed_once_with_the_same_result():
    model = build_model(tiny_config(output="residual"), pretrained()).freeze_pretrained().eval()
    x = state_inputs(tiny_states(1, seed=9)).expand(3, -1, -1, -1, -1).contiguous()
    with torch.no_grad():
        once = model.reconstruction(x)
        ae = model.autoencoder
        each = ae.decode(ae.quantize(ae.encode(x)))
    assert torch.allclose(once.occupancy_logits, each.occupancy_logits, atol=1e-5)
    assert torch.allclose(once.orientation, each.orientation, atol=1e-5)
    assert torch.allclose(model.frozen_bottom(x), ae.encoder_bottom(x), atol=1e-5)
    assert model.frozen_bottom(x).stride(0) == 0  # encoded once, expanded
    model.train()  # training the motion path: the frozen autoencoder stays in eval mode, still encoded once
    assert model.frozen_bottom(x).stride(0) == 0
