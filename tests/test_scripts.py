"""Every script in `scenes/` and `tools/` runs at its smallest size, so none can break unnoticed.

Each runs as a subprocess, headless, on the CPU, and must exit 0; scripts with `--json` must write valid JSON.
A script that another test already runs with checks of its output names that test in `ELSEWHERE` instead.
The GPU run scripts (`tools/*.sh`) run their CPU-safe steps: on a machine without CUDA the CUDA tests skip.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RUNS: dict[str, list[str]] = {
    "tools/bench_metrics.py": [
        "--strands",
        "30",
        "--points",
        "2000",
        "--seeds",
        "40",
        "--batch",
        "2",
        "--warmup",
        "0",
        "--repeats",
        "1",
        "--json",
        "{tmp}/out.json",
    ],
    "tools/bench_dynamics.py": [
        "--presets",
        "tiny",
        "--batch",
        "2",
        "--warmup",
        "0",
        "--repeats",
        "1",
        "--json",
        "{tmp}/out.json",
    ],
    "tools/bench_scene.py": ["--worlds", "1", "--steps", "2", "--json", "{tmp}/out.json"],
    "tools/contact_spread.py": [
        "--strands",
        "30",
        "--vertices",
        "8",
        "--steps",
        "4",
        "--every",
        "2",
        "--json",
        "{tmp}/out.json",
    ],
    "tools/contact_workload.py": ["--strands", "30", "--vertices", "8", "--at", "2", "--json", "{tmp}/out.json"],
    "tools/build_head.py": ["--voxel", "0.02", "--mesh-voxel", "0.01", "--out", "{tmp}/head"],
    "scenes/batched_strokes.py": ["--worlds", "2", "--strands", "16", "--vertices", "6", "--out", "{tmp}/b"],
    "tools/gpu_benchmarks.sh": ["{tmp}/gpu", "cpu", "cuda_tests"],
    "tools/compare_sim_gpu.sh": [str(ROOT), "{tmp}/cmp"],
}
"""Script -> arguments ({tmp}: a fresh folder)."""

ENV = {"tools/compare_sim_gpu.sh": {"STEPS": "this_tests"}}

ELSEWHERE = {
    "tools/bench_sim.py": "tests/sim/test_tools.py",
    "tools/bench_peers.py": "tests/sim/test_tools.py",
    "tools/bench_ik.py": "tests/robot/test_ik.py",
    "tools/bench_perception.py": "tests/perception/test_bench.py",
    "tools/bench_perception_rank.py": "tests/planning/test_ranking.py",
    "tools/bench_planning.py": "tests/planning/test_bench_planning.py",
    "tools/bench_datagen.py": "tests/data/test_generate.py",
    "tools/profile_rollout.py": "tests/data/test_generate.py",
    "tools/replay_world.py": "tests/data/test_generate.py",
    "tools/cuda_kernel_resources.py": "tests/sim/test_cuda_resources.py",
    "scenes/stroke_demo.py": "tests/test_scene_scripts.py",
}
"""Scripts run (with checks of what they write) by another test file."""

SOURCED = {"tools/gpu_steps.sh"}
"""Shell libraries sourced by the run scripts, not run on their own."""


def scripts() -> list[str]:
    found = [p for folder in ("tools", "scenes") for p in (ROOT / folder).iterdir() if p.suffix in (".py", ".sh")]
    return sorted(str(p.relative_to(ROOT)) for p in found)


def test_every_script_is_run_by_a_test():
    missing = [s for s in scripts() if s not in RUNS and s not in ELSEWHERE and s not in SOURCED]
    assert not missing, f"add these scripts to RUNS (or ELSEWHERE) in {Path(__file__).name}: {missing}"
    for script, test in ELSEWHERE.items():
        assert Path(script).name in (ROOT / test).read_text(), f"{test} does not run {script}"


@pytest.mark.parametrize("script", sorted(RUNS))
def test_script_runs_at_its_smallest_size(script, tmp_path):
    args = [a.replace("{tmp}", str(tmp_path)) for a in RUNS[script]]
    runner = ["bash"] if script.endswith(".sh") else [sys.executable]
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHON": sys.executable, **ENV.get(script, {})}
    done = subprocess.run(
        [*runner, str(ROOT / script), *args], cwd=ROOT, capture_output=True, text=True, timeout=900, env=env
    )
    assert done.returncode == 0, f"{script} exited {done.returncode}:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    if "--json" in args:
        json.loads(Path(args[args.index("--json") + 1]).read_text())
    if script.endswith(".sh"):
        assert "exit 0" in done.stdout, done.stdout[-2000:]
