"""Data parallel training on the CPU: torchrun with 2 gloo ranks reaches the weights of 1 rank with the same
global batch.

Tolerance: every step sees the same 8 samples either way, but the gradient mean is summed in another order
(1 rank: 2 micro-batches of 4 accumulated; 2 ranks: 1 micro-batch of 4 each, then an all-reduce), so the
weights agree to float32 rounding, not bit for bit: after 10 AdamW steps within atol 1e-6 + rtol 1e-5 (we
see ~3e-8 on this toy). The losses logged match to 1e-6 relative.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from hairbot.dynamics.training.checkpoint import load_checkpoint
from hairbot.dynamics.training.config import load_config
from hairbot.dynamics.training.loop import train
from hairbot.dynamics.training.phases import make_phase

ROOT = Path(__file__).resolve().parents[2]


def test_two_gloo_ranks_reach_the_weights_of_one(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2"]
    command += ["-m", "hairbot.cli", "train", "toy", "--steps", "10", "--no-progress", "--out", str(tmp_path / "two")]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)  # rank 0 alone prints
    assert (summary["world_size"], summary["step"]) == (2, 10)

    config = load_config("toy").replace(steps=10)
    phase = make_phase("toy", None, config)
    one = train(phase.make_task, phase.train_set, config, tmp_path / "one", eval_set=phase.eval_set, progress=False)
    assert one["world_size"] == 1

    a, b = load_checkpoint(tmp_path / "one"), load_checkpoint(tmp_path / "two")
    assert (a.meta["world_size"], b.meta["world_size"]) == (1, 2)
    assert {"rng.0.torch_cpu", "rng.1.torch_cpu"} <= set(b.tensors)  # both ranks' generators, for a resume
    for key, value in a.model_state().items():
        torch.testing.assert_close(b.model_state()[key], value, atol=1e-6, rtol=1e-5, msg=key)
    rows = [list(csv.DictReader(open(p / "log.csv"))) for p in (tmp_path / "one", tmp_path / "two")]
    assert [r["step"] for r in rows[0]] == [r["step"] for r in rows[1]]
    for r1, r2 in zip(*rows):
        for key in ("total", "mse", "l1", "eval_total"):
            if r1[key]:
                assert abs(float(r1[key]) - float(r2[key])) <= 1e-6 * abs(float(r1[key])) + 1e-6, (key, r1, r2)
    assert len(list((tmp_path / "two").glob("*.csv"))) == 1  # rank 1 writes nothing of its own
