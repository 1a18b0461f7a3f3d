"""tools/bench_perception.py runs at a tiny size and writes the results it promises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_bench_perception_smoke(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--views", "3", "--styles", "pixie", "--width", "64", "--strands", "40", "--vertices", "8"]
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools/bench_perception.py"), *args, "--poses", "sphere", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["settings"]["views"] == [3] and data["machine"]["cpu_count"] >= 1
    (case,) = data["cases"]
    assert case["style"] == "pixie" and case["views"] == 3
    for key in ("cd_point_mean_m", "cd_point_p90_m", "err_ori_mean_deg", "err_ori_p90_deg", "wall_s"):
        assert key in data["means"]["3"] and case[key] == case[key]  # present, not NaN
    assert "pixie" in done.stdout
