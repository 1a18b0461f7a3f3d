"""The hair phases through `hairbot train` on the tiny model preset, with in-memory stand-ins for the zarr
datasets: pretrain, then dynamics from its checkpoint with every autoencoder tensor frozen (codebooks too)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

import hairbot.data.dataset
from hairbot import cli
from hairbot.dynamics.training.checkpoint import load_checkpoint
from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.hair_tasks import DynamicsTask, PretrainTask
from hairbot.dynamics.training.loop import train
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_motion_map, tiny_states  # noqa: F401 (fixture)


class FakeStates(torch.utils.data.Dataset):
    """StateDataset's items (occupancy, orientation) on the tiny grid; `shards.grid` as the real one has."""

    def __init__(self, size=8, seed=0, grid=TINY.grid):
        self.states = tiny_states(size, seed)
        self.shards = SimpleNamespace(grid=grid)

    def __len__(self):
        return len(self.states.occupancy)

    def __getitem__(self, i):
        return {"occupancy": self.states.occupancy[i], "orientation": self.states.orientation[i], "index": i}


class FakeTransitions(FakeStates):
    """TransitionDataset's items: a state, a motion map [X, Y, Z, K, 2] and the next state."""

    def __init__(self, size=8, seed=0, grid=TINY.grid):
        super().__init__(size, seed, grid)
        self.after = tiny_states(size, seed + 1)
        self.motion = tiny_motion_map(size, seed + 2)

    def __getitem__(self, i):
        item = super().__getitem__(i)
        item.update(next_occupancy=self.after.occupancy[i], next_orientation=self.after.orientation[i])
        return {**item, "motion": self.motion[i]}


@pytest.fixture()
def fake_data(tmp_path, monkeypatch):
    sizes = {"train": 8, "unseen": 4}
    monkeypatch.setattr(hairbot.data.dataset, "StateDataset", lambda root, split: FakeStates(sizes[split], 0))
    monkeypatch.setattr(
        hairbot.data.dataset, "TransitionDataset", lambda root, split, motion: FakeTransitions(sizes[split], 5)
    )
    (tmp_path / "data").mkdir()
    return tmp_path / "data"


def config(preset, **fields):
    return json.dumps({"preset": preset, "model": "tiny", "steps": 4, "log_interval": 2, "eval_interval": 2, **fields})


def run_cli(argv, capsys):
    code = cli.main(["train", *argv, "--no-progress"])
    return (code, *capsys.readouterr())


def test_pretrain_then_dynamics_with_the_autoencoder_frozen(tmp_path, fake_data, capsys):
    pre, dyn = tmp_path / "pre", tmp_path / "dyn"
    code, out, err = run_cli(
        ["pretrain", "--data", str(fake_data), "--out", str(pre), "--config", config("pretrain-cpu")], capsys
    )
    assert code == 0, err
    summary = json.loads(out)
    assert summary["task"] == "pretrain" and summary["step"] == 4
    assert {"total", "focal", "dice", "orientation", "commitment"} <= set(summary["losses"]) and summary["eval"]

    argv = [
        "dynamics",
        "--data",
        str(fake_data),
        "--out",
        str(dyn),
        "--config",
        config("dynamics-cpu", pretrained=str(pre)),
    ]
    code, out, err = run_cli(argv, capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["task"] == "dynamics" and summary["model"] == str(dyn / "model")
    from hairbot.dynamics.learned import LearnedDynamics

    exported = LearnedDynamics.load(dyn / "model")
    assert exported.config == TINY
    final = load_checkpoint(dyn).model_state()
    for key, value in exported.model.state_dict().items():
        assert torch.equal(value, final[key]), key

    a, b = load_checkpoint(pre).model_state(), load_checkpoint(dyn).model_state()
    for key, value in a.items():
        assert torch.equal(b[f"autoencoder.{key}"], value), key  # frozen, codebooks included
    assert any(k.startswith("quantize_bottom.quantizer.codebook") for k in a)
    trained = [k for k in b if not k.startswith("autoencoder.")]
    assert trained and any(k.startswith("motion_encoder.") for k in trained)
    task = DynamicsTask(TINY, a)
    trainable = [n for n, p in task.model.named_parameters() if p.requires_grad]
    assert trainable and not any(n.startswith("autoencoder.") for n in trainable)
    optimised = {k.split(".")[2] for k in load_checkpoint(dyn).tensors if k.startswith("optimizer.state.")}
    assert len(optimised) == len(trainable)


def test_a_dataset_on_another_grid_is_refused(tmp_path, monkeypatch, capsys):
    other = TINY.grid.__class__(shape=(16, 16, 32), voxel_m=0.02, origin_m=TINY.grid.origin_m)
    monkeypatch.setattr(hairbot.data.dataset, "StateDataset", lambda root, split: FakeStates(4, 0, grid=other))
    code, out, err = run_cli(
        ["pretrain", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--config", config("pretrain-cpu")], capsys
    )
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "16x16x32 grid" in err and "model preset 'tiny' reads 8x8x16" in err


def test_dynamics_needs_a_pretrain_run(tmp_path, fake_data, capsys):
    argv = ["dynamics", "--data", str(fake_data), "--out", str(tmp_path / "o"), "--config", config("dynamics-cpu")]
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and "TrainConfig.pretrained: expected the folder of a pretrain run" in err
    code, _, err = run_cli(["toy", "--out", str(tmp_path / "toy"), "--steps", "2"], capsys)
    assert code == 0
    argv[-1] = config("dynamics-cpu", pretrained=str(tmp_path / "toy"))
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and "a 'toy' run, not a pretrain run" in err and len(err.strip().splitlines()) == 1


def test_pretraining_resumes_bit_identically_codebooks_included(tmp_path):
    cfg = TrainConfig(steps=4, global_batch=4, micro_batch=2, lr=1e-3, warmup_steps=1, log_interval=1,
                      checkpoint_interval=2, model="tiny")  # fmt: skip

    def run(name, **kw):
        return train(lambda: PretrainTask(TINY), FakeStates(8, 0), cfg, tmp_path / name, progress=False, **kw)

    run("whole")

    def kill(step):
        if step == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run("broken", on_step=kill)
    assert run("broken", resume=True)["start_step"] == 2
    a, b = load_checkpoint(tmp_path / "whole"), load_checkpoint(tmp_path / "broken")
    assert sorted(a.tensors) == sorted(b.tensors)
    for key in a.tensors:
        assert torch.equal(a.tensors[key], b.tensors[key]), key
