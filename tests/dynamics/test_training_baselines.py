"""The baselines through `hairbot train` on tiny presets with in-memory stand-ins for the zarr datasets: V-UNet
and PC-GNN end to end (every weight trains, the exported model is the last checkpoint's), V-1layer through
pretrain then dynamics, exact resume of both new phases, and one-line errors for a preset given to the wrong
phase."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

import hairbot.data.dataset
from hairbot import cli
from hairbot.dynamics.learned import LearnedDynamics
from hairbot.dynamics.presets import model_preset
from hairbot.dynamics.training.baseline_tasks import PointGNNTask, VUNetTask
from hairbot.dynamics.training.checkpoint import load_checkpoint
from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.loop import train
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_motion_map, tiny_poses, tiny_states  # noqa: F401


class FakeTransitions(torch.utils.data.Dataset):
    """TransitionDataset's items on the tiny grid: a state, key poses, a motion map and the next state."""

    def __init__(self, size=8, seed=0, motion_map=True):
        self.before, self.after = tiny_states(size, seed), tiny_states(size, seed + 1)
        self.tips, self.axes = tiny_poses(size, seed + 2)
        self.motion = tiny_motion_map(size, seed + 3) if motion_map else None
        self.shards = SimpleNamespace(grid=TINY.grid)

    def __len__(self):
        return len(self.tips)

    def __getitem__(self, i):
        item = {
            "occupancy": self.before.occupancy[i],
            "orientation": self.before.orientation[i],
            "next_occupancy": self.after.occupancy[i],
            "next_orientation": self.after.orientation[i],
            "key_tips": self.tips[i],
            "key_axes": self.axes[i],
            "index": i,
        }
        return item if self.motion is None else {**item, "motion": self.motion[i]}


class FakeStates(FakeTransitions):
    def __getitem__(self, i):
        return {"occupancy": self.before.occupancy[i], "orientation": self.before.orientation[i], "index": i}


@pytest.fixture()
def fake_data(tmp_path, monkeypatch):
    sizes = {"train": 8, "unseen": 4}

    def transitions(root, split, motion, motion_map=True):
        return FakeTransitions(sizes[split], 5, motion_map)

    monkeypatch.setattr(hairbot.data.dataset, "TransitionDataset", transitions)
    monkeypatch.setattr(hairbot.data.dataset, "StateDataset", lambda root, split: FakeStates(sizes[split], 0))
    (tmp_path / "data").mkdir()
    return tmp_path / "data"


def config(preset, model, **fields):
    return json.dumps({"preset": preset, "model": model, "steps": 4, "log_interval": 2, "eval_interval": 2, **fields})


def run_cli(argv, capsys):
    code = cli.main(["train", *argv, "--no-progress"])
    return (code, *capsys.readouterr())


@pytest.mark.parametrize(
    "phase, preset, model, losses",
    [
        ("v-unet", "v-unet-cpu", "v-unet-tiny", {"focal", "dice", "orientation"}),
        ("pc-gnn", "pc-gnn-cpu", "pc-gnn-tiny", {"chamfer", "cosine"}),
    ],
)
def test_a_baseline_trains_end_to_end_and_exports(phase, preset, model, losses, tmp_path, fake_data, capsys):
    out = tmp_path / phase
    argv = [phase, "--data", str(fake_data), "--out", str(out), "--config", config(preset, model, lr=1e-3)]
    code, stdout, err = run_cli(argv, capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["task"] == phase and summary["step"] == 4 and summary["eval"]
    assert losses | {"total"} <= set(summary["losses"])
    exported = LearnedDynamics.load(out)  # the run folder resolves to its model/
    assert exported.config == model_preset(model) and exported.name == phase
    final = load_checkpoint(out).model_state()
    assert sorted(final) == sorted(exported.model.state_dict())
    for key, value in exported.model.state_dict().items():
        assert torch.equal(value, final[key]), key
    initial = (VUNetTask if phase == "v-unet" else PointGNNTask)(model_preset(model)).model.state_dict()
    assert all(not torch.equal(initial[k], v) for k, v in final.items() if k.endswith("weight")), "a layer froze"


@pytest.mark.parametrize(
    "pretrained, model, name", [("v-1layer-tiny", "v-1layer-tiny", "v-1layer"), ("tiny", "v-film-tiny", "v-film")]
)
def test_latent_editing_baselines_pretrain_then_train_their_motion_path(
    pretrained, model, name, tmp_path, fake_data, capsys
):
    pre, dyn = tmp_path / "pre", tmp_path / "dyn"
    argv = ["pretrain", "--data", str(fake_data), "--out", str(pre), "--config", config("pretrain-cpu", pretrained)]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    settings = config("dynamics-cpu", model, pretrained=str(pre))
    code, stdout, err = run_cli(["dynamics", "--data", str(fake_data), "--out", str(dyn), "--config", settings], capsys)
    assert code == 0, err
    exported = LearnedDynamics.load(dyn)
    assert exported.name == name and exported.config == model_preset(model)
    a = load_checkpoint(pre).model_state()
    assert any("top" in k for k in a) == (name == "v-film")
    b = load_checkpoint(dyn).model_state()
    assert all(torch.equal(b[f"autoencoder.{k}"], v) for k, v in a.items())  # frozen


def test_a_preset_of_another_architecture_is_refused_in_one_line(tmp_path, fake_data, capsys):
    argv = ["v-unet", "--data", str(fake_data), "--out", str(tmp_path / "o"), "--config", config("v-unet-cpu", "tiny")]
    code, out, err = run_cli(argv, capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "'tiny' is a latent-editing model" in err and "hairbot train pretrain, then dynamics" in err
    argv = [
        "pretrain",
        "--data",
        str(fake_data),
        "--out",
        str(tmp_path / "p"),
        "--config",
        config("pretrain-cpu", "pc-gnn-tiny"),
    ]
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and "is a pc-gnn model" in err and "`hairbot train pc-gnn`" in err


@pytest.mark.parametrize("task, model", [(VUNetTask, "v-unet-tiny"), (PointGNNTask, "pc-gnn-tiny")])
def test_the_baselines_resume_bit_identically(task, model, tmp_path):
    cfg = TrainConfig(steps=4, global_batch=4, micro_batch=2, lr=1e-3, warmup_steps=1, log_interval=1,
                      checkpoint_interval=2, model=model)  # fmt: skip
    data = FakeTransitions(8, 0, motion_map=task is VUNetTask)

    def run(name, **kw):
        return train(lambda: task(model_preset(model)), data, cfg, tmp_path / name, progress=False, **kw)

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
