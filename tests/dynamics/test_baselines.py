"""The baselines' presets and weight files: the paper's numbers (V-1layer, V-FiLM, V-UNet, PC-GNN), JSON round
trips, save/load round trips of every architecture (config.json names it; files without it are the
latent-editing models, as the shipped weights), and one-line errors for a file of another architecture."""

from __future__ import annotations

import json

import pytest
import torch

from hairbot.dynamics.baseline_config import BASELINE_PRESETS, PointGNNConfig, VUNetConfig
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.presets import PRESETS, architecture_of, model_preset
from hairbot.dynamics.weights import CONFIG_FILE, WeightFileError, build_model, load_model, read_config, save_model
from hairbot.errors import ConfigError
from tests.dynamics._tiny import one_torch_thread, tiny_poses, tiny_states  # noqa: F401

SIZES = ("paper", "cpu-small", "tiny")


def test_every_baseline_has_a_preset_per_size():
    for base in ("v-film", "v-1layer", "v-unet", "pc-gnn"):
        assert all(f"{base}-{size}" in PRESETS for size in SIZES)
    for size in SIZES:  # the baselines read the grid and motion maps of the same size
        ours = model_preset("paper" if size == "paper" else size)
        for base in ("v-film", "v-1layer", "v-unet", "pc-gnn"):
            other = model_preset(f"{base}-{size}")
            assert other.grid == ours.grid and other.motion == ours.motion, (base, size)


def test_v_1layer_is_the_papers_single_level_ablation():
    c = model_preset("v-1layer-paper")
    ae = c.autoencoder
    assert not ae.hierarchical and ae.bottom_shape == (8, 8, 16) and ae.embed_dim == 32
    assert ae.bottom_codes.num_codes == 4096 and c.controlnet.conditioning == "controlnet"
    model = build_model(model_preset("v-1layer-tiny"))
    assert model.display_name == "v-1layer" and len(model.autoencoder.quantizers) == 1
    assert not hasattr(model.autoencoder, "encoder_top") and not hasattr(model, "control_top")
    film = model_preset("v-film-cpu-small")
    assert film.controlnet.conditioning == "film" and film.autoencoder == model_preset("cpu-small").autoencoder


@pytest.mark.parametrize("name", sorted(BASELINE_PRESETS))
def test_baseline_json_round_trip(name):
    c = model_preset(name)
    assert type(c).from_json(json.loads(json.dumps(c.to_json()))) == c


def test_bad_baseline_configs_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"VUNetConfig\.fusion_heads: expected a divisor") as err:
        VUNetConfig(fusion_heads=3).validate()
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"VUNetConfig\.channels: expected at most as many levels"):
        model_preset("v-unet-tiny").replace(channels=(4, 8, 8, 8))
    with pytest.raises(ConfigError, match=r"PointGNNConfig: unknown keys \['knn'\]"):
        PointGNNConfig.from_json({**PointGNNConfig().to_json(), "knn": 3})
    with pytest.raises(ConfigError, match=r"PointGNNConfig\.radius_m: expected a length > 0 m"):
        PointGNNConfig(radius_m=0.0).validate()
    with pytest.raises(ConfigError, match="unknown dynamics model preset 'v-unet'; valid: paper, cpu-small"):
        model_preset("v-unet")


@pytest.mark.parametrize("name", ["v-unet-tiny", "pc-gnn-tiny", "v-1layer-tiny", "v-film-tiny"])
def test_save_load_round_trip_predicts_the_same(name, tmp_path):
    torch.manual_seed(0)
    model = LearnedDynamics.from_config(name)
    for p in model.model.parameters():  # move every weight off its initial value (zero-initialised ones too)
        p.data.add_(0.01 * torch.randn_like(p))
    folder = model.save(tmp_path / "m")
    meta = json.loads((folder / CONFIG_FILE).read_text())
    assert meta["architecture"] == architecture_of(model.config)
    loaded = LearnedDynamics.load(folder)
    assert loaded.config == model.config and loaded.name == model.name
    for key, value in model.model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[key], value), key
    states, poses = tiny_states(2), tiny_poses(2)
    a, b = model.predict(states, poses), loaded.predict(states, poses)
    assert torch.equal(a.occupancy, b.occupancy) and torch.equal(a.orientation, b.orientation)


def test_files_without_an_architecture_are_latent_editing_and_mismatches_are_one_line(tmp_path):
    shipped = json.loads((load_model_folder("cpu-small") / CONFIG_FILE).read_text())
    old = tmp_path / "old"
    old.mkdir()
    (old / CONFIG_FILE).write_text(json.dumps({k: v for k, v in shipped.items() if k != "architecture"}))
    assert read_config(old) == DynamicsModelConfig.preset("cpu-small-residual")
    folder = save_model(build_model(model_preset("v-unet-tiny")), tmp_path / "m")
    meta = json.loads((folder / CONFIG_FILE).read_text())
    (folder / CONFIG_FILE).write_text(
        json.dumps({**meta, "architecture": "pc-gnn", "model": model_preset("pc-gnn-tiny").to_json()})
    )
    with pytest.raises(WeightFileError, match="does not match config.json") as err:
        load_model(folder)
    assert "\n" not in str(err.value)
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, "architecture": "gnn"}))
    with pytest.raises(WeightFileError, match="unknown architecture 'gnn'; valid: latent-editing, v-unet, pc-gnn"):
        load_model(folder)
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, "architecture": "latent-editing"}))
    with pytest.raises(WeightFileError, match="invalid model config: DynamicsModelConfig: unknown keys"):
        load_model(folder)


def load_model_folder(name):
    from hairbot.dynamics.weights import resolve

    return resolve(name)
