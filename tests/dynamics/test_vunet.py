"""The V-UNet baseline on the tiny preset: shapes and the paper's layout (4 levels to 4 x 4 x 8, fusion at every
level but the first), a few optimiser steps lower the loss on a fixed batch, predictions on the model's grid,
one-line errors for a mismatched grid or motion map."""

from __future__ import annotations

import pytest
import torch

from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.presets import model_preset
from hairbot.dynamics.vunet import VUNetDynamics
from hairbot.errors import ConfigError
from hairbot.state import GridConfig, HairState
from tests.dynamics._tiny import one_torch_thread, tiny_motion_map, tiny_poses, tiny_states  # noqa: F401

TINY = model_preset("v-unet-tiny")


def test_paper_layout_and_tiny_shapes():
    paper = model_preset("v-unet-paper")
    assert paper.grid.shape == (64, 64, 128) and paper.levels == 4 and paper.bottleneck_shape == (4, 4, 8)
    assert paper.first_fused_level == 1 and paper.motion.num_poses == 16
    torch.manual_seed(0)
    model = VUNetDynamics(TINY)
    assert TINY.levels == 2 and sorted(model.fuse) == ["1"]  # every level but the first
    out, losses = model(tiny_states(2), tiny_motion_map(2), target=tiny_states(2, seed=3))
    assert out.occupancy_logits.shape == (2, 8, 8, 16) and out.orientation.shape == (2, 8, 8, 16, 3)
    norms = out.orientation.norm(dim=-1)
    torch.testing.assert_close(norms, torch.ones_like(norms))
    assert {"focal", "dice", "orientation", "total"} <= set(losses) and float(losses["commitment"]) == 0.0


def test_training_steps_lower_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    model = VUNetDynamics(TINY).train()
    x, motion, target = tiny_states(2), tiny_motion_map(2), tiny_states(2, seed=3)
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(8):
        _, losses = model(x, motion, target)
        first = float(losses["total"].detach()) if first is None else first
        optimiser.zero_grad()
        losses["total"].backward()
        optimiser.step()
    assert float(model(x, motion, target)[1]["total"].detach()) < first


def test_predict_on_the_tiny_grid_and_clear_errors():
    torch.manual_seed(0)
    model = LearnedDynamics.from_config("v-unet-tiny")
    assert model.name == "v-unet" and model.grid == TINY.grid
    after = model.predict(tiny_states(3), tiny_poses(3))
    assert isinstance(after, HairState) and after.grid == TINY.grid and after.batch_shape == (3,)
    other = GridConfig(shape=(16, 16, 32), voxel_m=0.02, origin_m=TINY.grid.origin_m)
    wrong = HairState(occupancy=torch.zeros(1, 16, 16, 32, dtype=torch.bool), orientation=torch.zeros(1, 16, 16, 32, 3),
                      grid=other)  # fmt: skip
    with pytest.raises(ConfigError, match=r"grid \(16, 16, 32\) at 0.02 m differs") as err:
        model.predict(wrong, tiny_poses(1))
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"expected a motion map \[B, 8, 8, 16, 4, 2\]"):
        model.model(tiny_states(2), torch.zeros(2, 8, 8, 16, 3, 2))
    with pytest.raises(ConfigError, match=r"VUNetDynamics: expected input \[B, 4, 8, 8, 16\]"):
        model.model(torch.zeros(2, 4, 8, 8, 8), tiny_motion_map(2))
