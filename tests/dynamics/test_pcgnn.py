"""The PC-GNN baseline on the tiny preset: points sampled from occupied voxel centres, the untrained model is the
identity (zero-initialised predictor), graphs keep to `neighbours` within the radius, a few optimiser steps lower
the loss on a fixed batch, predictions are voxelized on the model's grid, mismatches are one-line errors."""

from __future__ import annotations

import pytest
import torch

from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.pcgnn import PointGNNDynamics, state_points
from hairbot.dynamics.presets import model_preset
from hairbot.errors import ConfigError
from hairbot.state import GridConfig, HairState
from tests.dynamics._tiny import TINY as TINY_EDITING
from tests.dynamics._tiny import one_torch_thread, tiny_poses, tiny_states  # noqa: F401

TINY = model_preset("pc-gnn-tiny")


def points(batch=2, seed=0):
    s = tiny_states(batch, seed, TINY_EDITING)
    return state_points(s.occupancy, s.orientation, TINY.grid, TINY.points, torch.Generator().manual_seed(seed))


def test_paper_numbers_and_state_points():
    paper = model_preset("pc-gnn-paper")
    assert (paper.points, paper.tool_points, paper.neighbours, paper.propagation_steps) == (2000, 10, 10, 10)
    states = tiny_states(2)
    xyz, dirs, nonempty = points()
    assert xyz.shape == dirs.shape == (2, TINY.points, 3) and nonempty.tolist() == [True, True]
    idx = ((xyz - torch.tensor(TINY.grid.origin_m)) / TINY.grid.voxel_m - 0.5).round().long()
    for b in range(2):
        assert states.occupancy[b][idx[b, :, 0], idx[b, :, 1], idx[b, :, 2]].all()  # occupied voxel centres
        torch.testing.assert_close(dirs[b], states.orientation[b][idx[b, :, 0], idx[b, :, 1], idx[b, :, 2]])
    empty = torch.zeros(1, *TINY.grid.shape, dtype=torch.bool)
    _, _, nonempty = state_points(empty, torch.zeros(1, *TINY.grid.shape, 3), TINY.grid, 8)
    assert nonempty.tolist() == [False]


def test_untrained_model_is_the_identity_and_a_few_steps_lower_the_loss():
    torch.manual_seed(0)
    model = PointGNNDynamics(TINY)
    (xyz, dirs, _), (tips, axes) = points(), tiny_poses(2, config=TINY_EDITING)
    (x, o), losses = model(xyz, dirs, tips, axes)
    assert losses == {} and torch.equal(x, xyz)
    torch.testing.assert_close(o, dirs)
    target = points(2, seed=5)[:2]
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(10):
        _, losses = model(xyz, dirs, tips, axes, target)
        first = float(losses["total"].detach()) if first is None else first
        optimiser.zero_grad()
        losses["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimiser.step()
    assert float(model(xyz, dirs, tips, axes, target)[1]["total"].detach()) < first


def test_tool_points_span_the_centre_line():
    model = PointGNNDynamics(TINY)
    tips, axes = tiny_poses(1, config=TINY_EDITING)
    tool = model.tool_points(tips, axes)  # [1, K, T, 3]
    assert tool.shape == (1, 4, TINY.tool_points, 3)
    torch.testing.assert_close(tool[:, :, 0], tips)
    torch.testing.assert_close(tool[:, :, -1], tips + TINY.motion.tool_length_m * axes)


def test_predict_on_the_tiny_grid_and_clear_errors():
    torch.manual_seed(0)
    model = LearnedDynamics.from_config("pc-gnn-tiny")
    assert model.name == "pc-gnn"
    states = tiny_states(2)
    after = model.predict(states, tiny_poses(2))
    assert isinstance(after, HairState) and after.grid == TINY.grid and after.batch_shape == (2,)
    assert torch.equal(after.occupancy & ~states.occupancy, torch.zeros_like(after.occupancy))  # identity points
    assert torch.equal(model.predict(states, tiny_poses(2)).occupancy, after.occupancy)  # seeded sampling
    other = GridConfig(shape=(16, 16, 32), voxel_m=0.02, origin_m=TINY.grid.origin_m)
    wrong = HairState(occupancy=torch.zeros(1, 16, 16, 32, dtype=torch.bool), orientation=torch.zeros(1, 16, 16, 32, 3),
                      grid=other)  # fmt: skip
    with pytest.raises(ConfigError, match=r"pc-gnn.predict: the states' grid \(16, 16, 32\)") as err:
        model.predict(wrong, tiny_poses(1))
    assert "\n" not in str(err.value)
    xyz, dirs, _ = points()
    with pytest.raises(ConfigError, match=r"expected key poses \[B, 4, 3\]"):
        model.model(xyz, dirs, torch.zeros(2, 3, 3), torch.zeros(2, 3, 3))
