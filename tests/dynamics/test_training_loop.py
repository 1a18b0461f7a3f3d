"""The training loop on the toy task: exact resume, frozen parameters, checkpoints without pickle, the log
and its picture, the batch order across world sizes."""

from __future__ import annotations

import csv
import functools
import json

import numpy as np
import pytest
import torch
from safetensors import safe_open

from hairbot.dynamics.training.checkpoint import complete_checkpoints, load_checkpoint
from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.errors import CheckpointError
from hairbot.dynamics.training.loop import train
from hairbot.dynamics.training.optim import make_optimizer
from hairbot.dynamics.training.plot import draw_loss_curves
from hairbot.dynamics.training.task import BatchStream
from hairbot.dynamics.training.toy import ToyDataset, ToyTask

CONFIG = TrainConfig(
    steps=8, global_batch=8, micro_batch=4, lr=1e-2, min_lr=1e-3, warmup_steps=2, log_interval=2,
    checkpoint_interval=3, eval_interval=4, eval_batches=2, keep_checkpoints=2,
)  # fmt: skip
"""8 steps over a 20-sample set (2 steps an epoch: the run crosses epochs), checkpoints at 3, 6 and 8."""


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Torch on one thread (two threads per process oversubscribe the two shared cores)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


class Killed(Exception):
    pass


def kill_at(step):
    def on_step(s):
        if s == step:
            raise Killed

    return on_step


def run(tmp_path, name, **kw):
    task = functools.partial(ToyTask, dropout=0.2)  # dropout: the resumed run must restore torch's RNG
    return train(
        task, ToyDataset(20, seed=1), CONFIG, tmp_path / name, eval_set=ToyDataset(8, seed=2), progress=False, **kw
    )


def losses_by_step(path):
    with open(path, newline="") as f:
        return {
            row["step"]: {k: v for k, v in row.items() if k not in ("samples_per_s", "elapsed_s")}
            for row in csv.DictReader(f)
        }


def test_a_killed_and_resumed_run_ends_bit_identical_to_an_uninterrupted_one(tmp_path):
    whole = run(tmp_path, "whole")
    with pytest.raises(Killed):
        run(tmp_path, "broken", on_step=kill_at(5))  # checkpoint at 3; steps 4 and 5 are lost
    assert load_checkpoint(tmp_path / "broken").step == 3
    resumed = run(tmp_path, "broken", resume=True)
    assert (resumed["start_step"], resumed["step"]) == (3, 8)
    a, b = load_checkpoint(tmp_path / "whole"), load_checkpoint(tmp_path / "broken")
    assert a.step == b.step == 8
    assert sorted(a.tensors) == sorted(b.tensors)
    for key in a.tensors:
        assert torch.equal(a.tensors[key], b.tensors[key]), key
    assert a.meta["scheduler"] == b.meta["scheduler"] and a.meta["optimizer"] == b.meta["optimizer"]
    assert losses_by_step(tmp_path / "whole" / "log.csv") == losses_by_step(tmp_path / "broken" / "log.csv")
    assert whole["losses"] == resumed["losses"]


def test_frozen_parameters_are_left_alone_by_the_optimiser(tmp_path):
    task = ToyTask()
    frozen = {n for n, p in task.model.named_parameters() if not p.requires_grad}
    assert frozen == {"stem.weight", "stem.bias"}
    optimised = {id(p) for g in make_optimizer(task.model, CONFIG).param_groups for p in g["params"]}
    assert not optimised & {id(p) for n, p in task.model.named_parameters() if n in frozen}

    torch.manual_seed(CONFIG.seed)
    start = ToyTask().model.state_dict()  # the loop seeds with config.seed before building the task
    run(tmp_path, "frozen")
    end = load_checkpoint(tmp_path / "frozen").model_state()
    for name in frozen:
        assert torch.equal(start[name], end[name]), name
    assert not torch.equal(start["body.0.weight"], end["body.0.weight"])


def test_checkpoints_are_safetensors_and_json_without_pickle(tmp_path):
    run(tmp_path, "files")
    paths = complete_checkpoints(tmp_path / "files")
    assert [p.name for p in paths] == ["step-00000006.json", "step-00000008.json"]  # keep_checkpoints = 2
    files = sorted(p.name for p in (tmp_path / "files" / "checkpoints").iterdir())
    assert files == [
        "step-00000006.json", "step-00000006.safetensors", "step-00000008.json", "step-00000008.safetensors"
    ]  # fmt: skip
    meta = json.loads(paths[-1].read_text())  # plain JSON
    with safe_open(str(paths[-1].with_suffix(".safetensors")), framework="pt") as f:  # plain safetensors
        keys = set(f.keys())
        assert f.metadata()["step"] == "8"
    assert {"model.body.0.weight", "model.stem.weight", "rng.0.torch_cpu", "rng.0.numpy_keys"} <= keys
    assert {k for k in keys if k.startswith("optimizer.state.")} == {
        f"optimizer.state.{i}.{n}" for i in range(4) for n in ("step", "exp_avg", "exp_avg_sq")
    }
    assert meta["step"] == 8 and meta["task"] == "toy" and meta["world_size"] == 1
    assert meta["data"] == {
        "epoch": 4, "step_in_epoch": 0, "steps_per_epoch": 2, "dataset_size": 20, "samples_seen": 64
    }  # fmt: skip
    assert TrainConfig.from_dict(meta["config"]) == CONFIG
    for path in (tmp_path / "files").rglob("*"):
        if path.is_file():
            head = path.read_bytes()[:2]
            assert head != b"\x80\x04" and head != b"PK", f"{path} looks like a pickle or torch.save file"


def test_the_log_and_its_picture(tmp_path):
    run(tmp_path, "log")
    with open(tmp_path / "log" / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["step"] for r in rows] == ["2", "4", "6", "8"]
    assert list(rows[0])[:4] == ["step", "total", "mse", "l1"]
    assert {"eval_total", "lr", "grad_norm", "samples_per_s"} <= set(rows[0])
    assert rows[0]["eval_total"] == "" and rows[1]["eval_total"] != ""
    assert float(rows[-1]["total"]) < float(rows[0]["total"])
    import cv2

    image = cv2.imread(str(tmp_path / "log" / "loss.png"))
    assert image is not None and image.shape == (480, 800, 3)
    assert (image < 250).any(axis=2).mean() > 0.02  # curves, axes and labels, not a blank page
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # several colours


def test_a_run_folder_with_checkpoints_needs_resume_and_the_same_config(tmp_path):
    run(tmp_path, "again")
    with pytest.raises(CheckpointError, match="holds checkpoints already"):
        run(tmp_path, "again")
    with pytest.raises(CheckpointError, match=r"another config \(lr 0.01 -> 0.02\)"):
        train(ToyTask, ToyDataset(20, seed=1), CONFIG.replace(lr=0.02), tmp_path / "again", resume=True, progress=False)
    with pytest.raises(CheckpointError, match="holds no complete checkpoint"):
        run(tmp_path, "never", resume=True)


def test_each_step_takes_the_same_samples_for_any_world_size():
    data = ToyDataset(21, seed=0)

    def samples(world, step):
        out = []
        for rank in range(world):
            stream = BatchStream(
                data, ToyTask().collate, global_batch=8, micro_batch=2, seed=5, rank=rank, world_size=world
            ).from_step(step)
            out += [int(i) for batch in next(stream) for i in batch["index"]]
        return sorted(out)

    for step in (0, 1, 2, 5):
        assert samples(1, step) == samples(2, step) == samples(4, step)
        assert len(set(samples(1, step))) == 8
    assert samples(1, 0) != samples(1, 2)  # another epoch, another order


def test_the_picture_of_no_data_is_still_an_image():
    image = draw_loss_curves({})
    assert image.shape == (480, 800, 3) and image.dtype == np.uint8


def test_a_resumed_run_given_more_steps_keeps_the_schedule_it_started_with(tmp_path):
    short = CONFIG.replace(steps=4, checkpoint_interval=4, eval_interval=0)
    train(ToyTask, ToyDataset(20, seed=1), short, tmp_path / "r", progress=False)
    longer = train(ToyTask, ToyDataset(20, seed=1), short.replace(steps=6), tmp_path / "r", resume=True, progress=False)
    assert (longer["start_step"], longer["step"]) == (4, 6)
    assert longer["losses"]["lr"] == pytest.approx(CONFIG.min_lr)  # the cosine ended at step 4, as first planned
    assert load_checkpoint(tmp_path / "r").meta["scheduler"]["lr_lambdas"][0]["decay_steps"] == 4
