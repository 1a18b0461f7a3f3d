"""The simulator as a dynamics model: strokes move the strands, states land on the grid, outputs repeat."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot.dynamics import Motions, SimulatorConfig, SimulatorDynamics
from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.head import default_head
from hairbot.state import GridConfig, HairState, voxelize_strands
from hairbot.stroke import scalp_stroke

GRID = GridConfig(shape=(32, 32, 64), voxel_m=0.0105, origin_m=(-0.168, -0.184, -0.50))


def crown_back(depth: float = 0.005):
    """A stroke from the crown toward the nape, `depth` m above the scalp (through the hair at 5 mm)."""
    return scalp_stroke(default_head(), [0.0, 0.0, 1.0], [0.0, -0.7, 0.7], depth=depth, approach=0.03, speed_m_s=0.12)


@pytest.fixture(scope="module")
def hair():
    return make_hairstyle("short_crop", num_strands=30, num_vertices=8, seed=0)


def test_a_stroke_through_the_hair_moves_it_and_the_rollout_repeats(hair):
    model = SimulatorDynamics(hair.positions, grid=GRID, twist_gap=hair.twist_gap)
    strokes = [crown_back(), crown_back(depth=0.03)]
    rest = voxelize_strands(hair.positions, GRID)
    states = HairState.stack([rest, rest])
    x = np.repeat(hair.positions[None], 2, axis=0)
    after, strands = model.predict_with_strands(states, strokes, strands=x)
    assert after.grid == GRID and after.batch_shape == (2,) and isinstance(after.occupancy, torch.Tensor)
    moved = np.linalg.norm(strands - x, axis=-1).max(axis=(1, 2))
    assert moved[0] > 5e-3  # combed through
    assert moved[1] < 1e-4  # 3 cm above the scalp: over the 6 cm crop's roots, the hair is not touched
    assert not torch.equal(after.occupancy[0], torch.as_tensor(rest.occupancy))
    again = model.predict(states[:1], strokes[:1], strands=x[:1])
    assert torch.equal(again.occupancy[0], after.occupancy[0])
    # The predicted strands feed the next step; key poses (timed at the default speed) work too.
    poses = Motions.from_strokes(strokes[:1], model.motion.num_poses)
    nxt, _ = model.predict_with_strands(after[:1], poses, strands=strands[:1])
    assert nxt.batch_shape == (1,)


def test_bad_inputs_say_what_is_missing(hair):
    model = SimulatorDynamics(hair.positions, grid=GRID)
    stroke = [crown_back()]
    state = HairState.stack([voxelize_strands(hair.positions, GRID)])
    with pytest.raises(ConfigError, match="pass strands"):
        model.predict(state, stroke)
    with pytest.raises(ConfigError, match=r"expected finite strands \[1, 30, 8, 3\]"):
        model.predict(state, stroke, strands=np.zeros((1, 30, 7, 3)))
    with pytest.raises(ConfigError, match="1 states but 2 motions"):
        model.predict(state, stroke * 2, strands=hair.positions[None])
    with pytest.raises(ConfigError, match="grid"):
        model.predict(HairState.stack([voxelize_strands(hair.positions)]), stroke, strands=hair.positions[None])
    with pytest.raises(ConfigError, match=r"^SimulatorConfig\.settle_s: expected a finite value >= 0 s, got -1"):
        SimulatorDynamics(hair.positions, config=SimulatorConfig(settle_s=-1.0))
    with pytest.raises(ConfigError, match=r"expected finite rest positions \[S, N>=2, 3\]"):
        SimulatorDynamics(hair.positions[:, :1])
