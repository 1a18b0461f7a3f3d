"""The dynamics interface: inputs checked once, motions from strokes or arrays, the identity model."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot.dynamics import IdentityDynamics, Motions
from hairbot.errors import ConfigError
from hairbot.head import default_head
from hairbot.state import GridConfig, HairState, key_poses
from hairbot.stroke import scalp_stroke

GRID = GridConfig(shape=(8, 8, 16), voxel_m=0.04, origin_m=(-0.16, -0.16, -0.5))


def states(batch: int, grid: GridConfig = GRID) -> HairState:
    rng = np.random.default_rng(0)
    occ = rng.random((batch, *grid.shape)) < 0.2
    ori = np.zeros((*occ.shape, 3), np.float32)
    ori[occ] = [0.0, 0.0, 1.0]
    return HairState(occupancy=occ, orientation=ori, grid=grid)


def test_identity_returns_the_states_and_motions_come_from_strokes_or_arrays():
    stroke = scalp_stroke(default_head(), np.array([0.2, 0.5, 1.0]), np.array([0.2, -0.5, 0.9]))
    model = IdentityDynamics(grid=GRID)
    before = states(2)
    after = model.predict(before, [stroke, stroke])
    assert torch.equal(after.occupancy, torch.as_tensor(before.occupancy))
    tips, axes = key_poses(stroke, model.motion.num_poses)
    motions = Motions.coerce([stroke, stroke], model.motion.num_poses)
    np.testing.assert_allclose(motions.tips[1].numpy(), tips, rtol=0, atol=1e-7)
    np.testing.assert_allclose(motions.axes[0].numpy(), axes, rtol=0, atol=1e-7)
    again = Motions.coerce((np.stack([tips, tips]), np.stack([axes, axes])), 16)
    assert torch.equal(again.tips, motions.tips)


def test_bad_inputs_name_what_is_wrong():
    model = IdentityDynamics(grid=GRID)
    poses = (np.zeros((2, 16, 3)), np.ones((2, 16, 3)))
    with pytest.raises(ConfigError, match="grid"):
        model.predict(states(2, GridConfig()), poses)
    with pytest.raises(ConfigError, match="2 states but 3 motions"):
        model.predict(states(2), (np.zeros((3, 16, 3)), np.ones((3, 16, 3))))
    with pytest.raises(ConfigError, match=r"\[B, K, 3\]"):
        model.predict(states(2), (np.zeros((2, 16)), np.ones((2, 16))))
    with pytest.raises(ConfigError, match="finite"):
        model.predict(states(2), (np.full((2, 16, 3), np.nan), np.ones((2, 16, 3))))
    with pytest.raises(ConfigError, match="expected Motions"):
        model.predict(states(2), "a stroke")
