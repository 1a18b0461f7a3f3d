"""Dynamics model configs: the paper's sizes, the cpu-small grid over the same box, JSON round trips and
one-line errors for bad values and unknown keys."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hairbot.dynamics.config import PRESETS, AutoencoderConfig, DynamicsModelConfig, QuantizerConfig
from hairbot.dynamics.weights import build_model
from hairbot.errors import ConfigError
from hairbot.state import GridConfig


def test_paper_preset_has_the_papers_sizes():
    c = DynamicsModelConfig.preset("paper")
    ae = c.autoencoder
    assert c.grid == GridConfig() and ae.grid.shape == (64, 64, 128)
    assert ae.bottom_shape == (16, 16, 32) and ae.top_shape == (8, 8, 16)
    assert (ae.bottom_channels, ae.top_channels, ae.embed_dim) == (256, 512, 32)
    assert ae.bottom_codes.num_codes == ae.top_codes.num_codes == 2048
    assert c.motion.num_poses == 16 and c.motion.contact_radius_voxels == 3.0


def test_cpu_small_covers_the_default_box_with_voxels_twice_as_large():
    c = DynamicsModelConfig.preset("cpu-small")
    default = GridConfig()
    assert c.grid.shape == (32, 32, 64)
    assert c.grid.voxel_m == pytest.approx(2 * default.voxel_m)
    assert c.grid.origin_m == default.origin_m
    np.testing.assert_allclose(c.grid.upper_m, default.upper_m, atol=1e-12)
    # the same physical contact radius as the paper's 3 voxels of 5.25 mm
    assert c.motion.contact_radius_voxels * c.grid.voxel_m == pytest.approx(3 * default.voxel_m)


def test_cpu_small_weighs_well_under_8_mb():
    model = build_model(DynamicsModelConfig.preset("cpu-small"))
    size = sum(t.numel() * t.element_size() for t in model.state_dict().values())
    assert size < 6e6, size


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_json_round_trip(name):
    c = DynamicsModelConfig.preset(name)
    assert DynamicsModelConfig.from_json(c.to_json()) == c


def test_unknown_keys_and_bad_values_are_one_line_errors():
    data = DynamicsModelConfig.preset("tiny").to_json()
    data["autoencoder"]["bottom_codes"]["decay_rate"] = 0.9
    with pytest.raises(ConfigError, match=r"autoencoder\.bottom_codes: unknown keys \['decay_rate'\]") as err:
        DynamicsModelConfig.from_json(data)
    assert "\n" not in str(err.value)
    data = DynamicsModelConfig.preset("tiny").to_json()
    data["autoencoder"]["top_codes"]["num_codes"] = "many"
    with pytest.raises(ConfigError, match="wrong type"):
        DynamicsModelConfig.from_json(data)
    with pytest.raises(ConfigError, match=r"DynamicsModelConfig: unknown keys \['extra'\]"):
        DynamicsModelConfig.from_json({**DynamicsModelConfig().to_json(), "extra": 1})
    with pytest.raises(ConfigError, match=r"AutoencoderConfig\.bottom_shape: expected grid\.shape"):
        AutoencoderConfig(bottom_shape=(16, 16, 16)).validate()
    with pytest.raises(ConfigError, match=r"QuantizerConfig\.decay: expected a value in \[0, 1\), got 1\.0"):
        QuantizerConfig(decay=1.0).validate()
    tiny = DynamicsModelConfig.preset("tiny")
    with pytest.raises(ConfigError, match=r"ControlNetConfig\.fusion_heads: expected a divisor of D1 = 8"):
        tiny.replace(controlnet=dataclasses.replace(tiny.controlnet, fusion_heads=3))
    with pytest.raises(ConfigError, match="unknown dynamics model preset 'big'; valid: paper, cpu-small, tiny"):
        DynamicsModelConfig.preset("big")
