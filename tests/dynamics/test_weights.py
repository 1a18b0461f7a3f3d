"""Saved models: a save/load round trip predicts identically; a missing, truncated or mismatched checkpoint and
an unknown name are one-line errors naming the problem; a model never predicts states of another grid."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.protocol import Motions
from hairbot.dynamics.weights import CONFIG_FILE, WEIGHTS_FILE, WeightFileError
from hairbot.errors import ConfigError
from hairbot.state import GridConfig, HairState, canonical_sign
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_config, tiny_poses, tiny_states  # noqa: F401


def trained_like(conditioning: str = "controlnet") -> LearnedDynamics:
    """A tiny model whose every parameter and codebook is random (so a lost tensor changes predictions)."""
    torch.manual_seed(0)
    model = LearnedDynamics.from_config(tiny_config(conditioning=conditioning))
    with torch.no_grad():
        for p in model.model.parameters():
            p.add_(torch.randn_like(p) * 0.1)
        for q in model.model.autoencoder.quantizers:
            q.codebook.copy_(torch.randn_like(q.codebook))
    return model


@pytest.mark.parametrize("conditioning", ["controlnet", "film"])
def test_save_load_round_trip_predicts_identically(tmp_path, conditioning):
    model = trained_like(conditioning)
    folder = model.save(tmp_path / "m")
    assert (folder / WEIGHTS_FILE).is_file() and (folder / CONFIG_FILE).is_file()
    loaded = LearnedDynamics.load(folder)
    assert loaded.config == model.config and loaded.name == model.name
    states, motions = tiny_states(3), Motions(*tiny_poses(3))
    a, b = model.predict(states, motions), loaded.predict(states, motions)
    assert torch.equal(a.occupancy, b.occupancy) and torch.equal(a.orientation, b.orientation)
    for k, v in model.model.state_dict().items():
        assert torch.equal(v, loaded.model.state_dict()[k]), k


def one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text, text
    return text


def test_bad_checkpoints_are_one_line_errors(tmp_path):
    folder = trained_like().save(tmp_path / "m")
    with pytest.raises(WeightFileError, match="no such folder") as err:
        LearnedDynamics.load(tmp_path / "absent")
    one_line(err)
    with pytest.raises(WeightFileError, match=r"no shipped weights of that name \(shipped: cpu-small\)") as err:
        LearnedDynamics.load("dymo-paper")
    one_line(err)

    data = (folder / WEIGHTS_FILE).read_bytes()
    (folder / WEIGHTS_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(WeightFileError, match="truncated or corrupt") as err:
        LearnedDynamics.load(folder)
    assert WEIGHTS_FILE in one_line(err)
    (folder / WEIGHTS_FILE).unlink()
    with pytest.raises(WeightFileError, match="model.safetensors: missing") as err:
        LearnedDynamics.load(folder)
    one_line(err)

    folder = trained_like().save(tmp_path / "m2")
    meta = json.loads((folder / CONFIG_FILE).read_text())
    wider = DynamicsModelConfig.from_json(meta["model"]).to_json()
    wider["autoencoder"]["bottom_channels"] = 16
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, "model": wider}))
    with pytest.raises(WeightFileError, match="does not match config.json: .* is torch.float32") as err:
        LearnedDynamics.load(folder)
    one_line(err)
    single = {**meta["model"], "autoencoder": {**meta["model"]["autoencoder"], "hierarchical": False}}
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, "model": single}))
    with pytest.raises(WeightFileError, match="tensors the config does not build") as err:
        LearnedDynamics.load(folder)
    one_line(err)
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, "model": {**meta["model"], "size": 3}}))
    with pytest.raises(WeightFileError, match=r"invalid model config: DynamicsModelConfig: unknown keys \['size'\]"):
        LearnedDynamics.load(folder)
    (folder / CONFIG_FILE).write_text("{not json")
    with pytest.raises(WeightFileError, match="not readable JSON") as err:
        LearnedDynamics.load(folder)
    one_line(err)


def test_states_on_another_grid_are_refused():
    model = trained_like()
    other = GridConfig(shape=(8, 8, 16), voxel_m=0.05, origin_m=(-0.16, -0.16, -0.5))
    s = tiny_states(1)
    wrong = HairState(occupancy=s.occupancy, orientation=s.orientation, grid=other)
    with pytest.raises(ConfigError, match="grid") as err:
        model.predict(wrong, Motions(*tiny_poses(1)))
    one_line(err)


def test_the_shipped_cpu_small_model_loads_and_predicts_on_its_grid():
    from hairbot.dynamics.config import CPU_SMALL_GRID
    from hairbot.dynamics.weights import SHIPPED

    folder = Path(SHIPPED["cpu-small"])
    assert sum(f.stat().st_size for f in folder.iterdir()) <= 8 * 2**20  # small enough to commit
    model = LearnedDynamics.load("cpu-small")
    assert model.grid == CPU_SMALL_GRID and not model.model.training
    rng = np.random.default_rng(0)
    occupancy = rng.random((1, *CPU_SMALL_GRID.shape)) < 0.05
    orientation = np.where(occupancy[..., None], canonical_sign(rng.normal(size=(*occupancy.shape, 3))), 0.0)
    orientation = (orientation / np.maximum(np.linalg.norm(orientation, axis=-1, keepdims=True), 1e-9)).astype(
        np.float32
    )
    state = HairState(occupancy=occupancy, orientation=orientation, grid=CPU_SMALL_GRID)
    middle = np.asarray(CPU_SMALL_GRID.origin_m) + 0.5 * np.asarray(CPU_SMALL_GRID.shape) * CPU_SMALL_GRID.voxel_m
    tips = np.linspace(middle, middle + [0.05, 0.0, 0.0], model.motion.num_poses)[None].astype(np.float32)
    axes = np.tile(np.float32([0.0, 0.0, 1.0]), (1, model.motion.num_poses, 1))
    predicted = model.predict(state, (tips, axes))
    assert predicted.batch_shape == (1,) and predicted.grid == CPU_SMALL_GRID and predicted.occupancy.any()
