"""Pre-training states: variations of the training styles only, neat or deformed without stretching or entering
the head, the same item on every call."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot.data.pretraining import PretrainStates, PretrainStatesConfig, deform_strands, style_variation
from hairbot.errors import ConfigError
from hairbot.hair.styles import TRAIN_STYLES, make_hairstyle, style_config
from hairbot.head import default_head
from hairbot.state import GridConfig

SMALL = dict(num_strands=30, num_vertices=12)


def test_a_deformation_keeps_roots_and_segment_lengths_and_stays_outside_the_head():
    hair = make_hairstyle("long_straight_middle", **SMALL, seed=3).positions
    out = deform_strands(hair, np.random.default_rng(0), amplitude_m=0.03)
    np.testing.assert_array_equal(out[:, :2], hair[:, :2])
    np.testing.assert_allclose(
        np.linalg.norm(np.diff(out, axis=1), axis=-1), np.linalg.norm(np.diff(hair, axis=1), axis=-1), atol=2e-6
    )
    assert default_head().sdf(out[:, 2:].reshape(-1, 3).astype(np.float64)).min() > -2e-4
    moved = np.linalg.norm(out - hair, axis=-1).max()
    assert 0.005 < moved < 0.1, moved


def test_variations_differ_from_the_preset_within_the_jitter():
    rng = np.random.default_rng(1)
    base = style_config("wavy_medium", **SMALL)
    cfg = style_variation("wavy_medium", rng, 0.15, **SMALL)
    assert cfg.seed != base.seed and cfg.name == base.name
    assert cfg.length != base.length and abs(cfg.length / base.length - 1.0) <= 0.15 + 1e-12


def test_items_are_deterministic_training_styles_on_the_grid():
    grid = GridConfig(shape=(16, 16, 32), voxel_m=0.021, origin_m=(-0.168, -0.184, -0.50))
    data = PretrainStates(PretrainStatesConfig(count=4, grid=grid, deformed_fraction=0.5, **SMALL))
    a, b = data[2], data[2]
    assert torch.equal(a["occupancy"], b["occupancy"]) and torch.equal(a["orientation"], b["orientation"])
    assert a["occupancy"].shape == grid.shape and a["occupancy"].any()
    styles = {data[i]["style"] for i in range(len(data))}
    assert styles <= set(TRAIN_STYLES)
    occupied = a["orientation"][a["occupancy"]]
    torch.testing.assert_close(occupied.norm(dim=-1), torch.ones(len(occupied)), atol=1e-5, rtol=0)
    with pytest.raises(IndexError):
        data[4]


def test_unseen_or_unknown_styles_are_refused():
    with pytest.raises(ConfigError, match="unseen"):
        PretrainStatesConfig(styles=("pixie",))
    with pytest.raises(ConfigError, match="unknown"):
        PretrainStatesConfig(styles=("no_such_style",))
    with pytest.raises(ConfigError, match="count"):
        PretrainStatesConfig(count=0)
