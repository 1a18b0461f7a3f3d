"""`hairbot sim`, the README's main command, at a tiny size: files, summary keys, physics checks."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from hairbot.hair.io import load_hair


def test_hairbot_sim_writes_strands_renders_and_checks(tmp_path):
    out = tmp_path / "sim"
    cmd = [sys.executable, "-m", "hairbot.cli", "sim", "--preset", "cpu-small", "--steps", "30", "--strands", "30",
           "--vertices", "10", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    for key in ("max_stretch", "max_head_penetration_m", "max_root_drift_m", "steps", "wall_s"):
        assert key in summary, key
    assert summary["steps"] == 30 and summary["max_stretch"] < 0.01 and summary["max_root_drift_m"] < 1e-6
    assert summary["max_head_penetration_m"] < 1e-3 and summary["max_tool_penetration_m"] < 1e-3
    initial, final = load_hair(out / "initial.npz"), load_hair(out / "final.npz")
    assert initial.positions.shape == final.positions.shape == (30, 10, 3)
    np.testing.assert_allclose(final.positions[:, 0], initial.positions[:, 0], atol=1e-6)
    assert (out / "initial.png").stat().st_size > 1000 and (out / "final.png").stat().st_size > 1000


def test_hairbot_sim_rejects_an_unknown_preset_in_one_line(tmp_path):
    cmd = [sys.executable, "-m", "hairbot.cli", "sim", "--preset", "nope", "--out", str(tmp_path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "unknown simulator preset 'nope'; valid: paper, cpu-small" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
