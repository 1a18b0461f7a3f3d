"""The runnable scene scripts work headless at a tiny size and write what they promise."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def test_stroke_demo_plans_executes_and_renders(tmp_path):
    cmd = [sys.executable, str(SCENES / "stroke_demo.py"), "--out", str(tmp_path), "--strands", "20", "--vertices", "8"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env={**os.environ, "MUJOCO_GL": "egl"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout) == json.loads((tmp_path / "summary.json").read_text())  # stdout: the JSON only
    assert "Warp" not in done.stdout and "100%" in done.stderr  # Warp quiet; the progress bar on stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] and all(summary["checks"].values())
    assert summary["strands_moved_over_5mm"] > 0
    for name in ("before.png", "after.png"):
        assert (tmp_path / name).stat().st_size > 5000


def test_batched_contact_sheet_labels_each_world():
    """Every world's panel pair has a label bar (world index, strands moved) and the comb's path drawn."""
    import numpy as np

    from hairbot.demos.batched_strokes import contact_sheet
    from hairbot.hair.render import PATH_COLOR, render_strands
    from hairbot.hair.styles import make_hairstyle

    hair = make_hairstyle("short_crop", num_strands=20, num_vertices=8)
    final = np.stack([hair.positions] * 3)
    path = np.array([[0.05, 0.05, 0.15], [0.06, 0.0, 0.16], [0.05, -0.05, 0.15]])
    sheet = contact_sheet(final, [0, 7, 20], [path] * 3, "short_crop")
    panel_h = render_strands(hair.positions, view="side", size=(200, 220)).shape[0]
    title, gap, bar = 24, 4, 20
    assert sheet.shape[0] == title + 2 * (bar + panel_h) + 3 * gap  # 3 worlds, 2 per row
    labels = []
    for row in range(2):
        y = title + gap + row * (bar + panel_h + gap)
        for col in range(2 if row == 0 else 1):
            x = gap + col * (400 + gap)
            strip = sheet[y : y + bar, x : x + 400]
            assert (strip < 80).all(-1).sum() > 40 and (strip == 255).all(-1).mean() > 0.5  # dark text on white
            labels.append(strip)
    assert not np.array_equal(labels[0], labels[1]) and not np.array_equal(labels[1], labels[2])
    assert (np.abs(sheet.astype(int) - PATH_COLOR).sum(-1) < 10).sum() > 60
