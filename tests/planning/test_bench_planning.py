"""tools/bench_planning.py runs at a tiny size and writes the timings and breakdown it promises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_bench_planning_smoke(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--strands", "30", "--vertices", "8", "--samples", "3", "--warmup", "0", "--repeats", "2"]
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools/bench_planning.py"), *args, "--dynamics", "identity", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads(out.read_text())
    settings, summary = data["settings"], data["summary"]
    assert settings["samples"] == 3 and settings["horizon"] == 2 and settings["predictions_per_iteration"] == 6
    assert data["machine"]["cpu_count"] >= 1 and "load_average" in data["machine"]
    runs = [r for r in data["runs"] if not r["warmup"]]
    assert len(runs) == 2
    for run in runs:
        # The stages partition the plan's wall time; the identity model's costs tie, so every sample is checked.
        assert sum(run["stages_s"].values()) == pytest.approx(run["wall_s"], rel=1e-6)
        assert run["robot_checks"] >= 3 and run["stages_s"]["robot_checks"] > 0 and run["stages_s"]["cost"] > 0
    assert summary["min_s"] <= summary["median_s"]
    assert sum(summary["stages_fraction"].values()) == pytest.approx(1.0)
