"""`LearnedDynamics` behind the `DynamicsModel` interface: states on its grid from key poses, batches split into
chunks give the same states (to float round-off), and the model is left in the mode it was in."""

from __future__ import annotations

import torch

from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.protocol import Motions
from hairbot.state import HairState, motion_map_from_poses
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_poses, tiny_states  # noqa: F401


def test_predict_returns_states_on_the_models_grid():
    torch.manual_seed(0)
    model = LearnedDynamics.from_config("tiny")
    assert model.grid == TINY.grid and model.motion == TINY.motion and model.name == "dymo"
    states, (tips, axes) = tiny_states(3), tiny_poses(3)
    after = model.predict(states, (tips, axes))
    assert isinstance(after, HairState) and after.grid == TINY.grid and after.batch_shape == (3,)
    norms = after.orientation[after.occupancy].norm(dim=-1)
    torch.testing.assert_close(norms, torch.ones_like(norms))
    # the same as running the network on the motion map by hand
    out, _ = model.model(states, motion_map_from_poses(tips, axes, TINY.grid, TINY.motion))
    assert torch.equal(model.model.autoencoder.to_state(out).occupancy, after.occupancy)


def test_chunked_batches_match_and_the_mode_is_restored():
    torch.manual_seed(0)
    whole = LearnedDynamics.from_config("tiny")
    chunked = LearnedDynamics(whole.model, max_batch=2)
    states, motions = tiny_states(5), Motions(*tiny_poses(5))
    whole.model.train()
    a = whole.predict(states, motions)
    assert whole.model.training and not whole.model.autoencoder.training
    b = chunked.predict(states, motions)
    assert torch.equal(a.occupancy, b.occupancy)
    torch.testing.assert_close(a.orientation, b.orientation)  # batch size changes the float sums' order


def test_a_predicting_model_trains_on_afterwards():
    """Predictions on the CPU run with channels-last weights; the weights come back to the default layout, so
    a training step after them (fine-tuning a loaded model) runs its backward as before."""
    torch.manual_seed(0)
    model = LearnedDynamics.from_config("tiny")
    states, (tips, axes) = tiny_states(2), tiny_poses(2)
    model.predict(states, (tips, axes))
    assert all(p.is_contiguous() for p in model.model.parameters())
    editor = model.model.train()
    _, losses = editor(states, motion_map_from_poses(tips, axes, TINY.grid, TINY.motion), states)
    losses["total"].backward()
    trained = [p for p in editor.parameters() if p.requires_grad]
    assert trained and all(p.grad is not None and torch.isfinite(p.grad).all() for p in trained)
