"""`hairbot sim`, the README's simulator demo, at a tiny size: files, summary keys, physics checks."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from hairbot.hair.io import load_hair


def test_hairbot_sim_writes_strands_renders_and_checks(tmp_path):
    out = tmp_path / "sim"
    cmd = [
        sys.executable,
        "-m",
        "hairbot.cli",
        "sim",
        "--preset",
        "cpu-small",
        "--steps",
        "30",
        "--strands",
        "30",
        "--vertices",
        "10",
        "--out",
        str(out),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    # stdout is only the JSON summary (Warp's banner and module-load lines are off); the progress bar is on stderr
    printed = json.loads(done.stdout)
    assert printed["steps"] == 30 and "Warp" not in done.stdout and "Module " not in done.stdout
    assert "Warp CUDA warning" not in done.stderr and "initialized" not in done.stderr
    assert "30/30" in done.stderr  # tqdm's bar
    summary = json.loads((out / "summary.json").read_text())
    for key in ("max_stretch", "max_head_penetration_m", "max_root_drift_m", "steps", "wall_s"):
        assert key in summary, key
    assert summary["steps"] == 30 and summary["max_stretch"] < 0.01 and summary["max_root_drift_m"] < 1e-6
    assert summary["max_head_penetration_m"] < 1e-3 and summary["max_tool_penetration_m"] < 1e-3
    initial, final = load_hair(out / "initial.npz"), load_hair(out / "final.npz")
    assert initial.positions.shape == final.positions.shape == (30, 10, 3)
    np.testing.assert_allclose(final.positions[:, 0], initial.positions[:, 0], atol=1e-6)
    assert (out / "initial.png").stat().st_size > 1000 and (out / "final.png").stat().st_size > 1000
    assert (out / "compare.png").stat().st_size > 1000


def test_default_steps_run_the_whole_stroke_and_let_the_hair_settle():
    from hairbot.demos.sim_stroke import (
        DEFAULT_SETTLE_S,
        DemoConfig,
        demo_steps,
        demo_stroke,
    )
    from hairbot.head import default_head

    assert DemoConfig().steps is None
    stroke = demo_stroke(default_head())
    steps = demo_steps(stroke, 0.01)
    assert steps * 0.01 >= stroke.duration_s + DEFAULT_SETTLE_S - 1e-9
    assert steps == int(np.ceil(stroke.duration_s / 0.01)) + 200
    assert demo_steps(None, 0.01) == 200 and demo_steps(stroke, 0.01, settle_s=0.0) == 211


def test_compare_picture_labels_before_and_after_and_draws_the_comb():
    """compare.png: a title, a label bar over each row, the comb's path and the comb in their colours, the
    moved strands highlighted, and a legend."""
    from hairbot.demos.sim_stroke import (
        _MOVED_COLOR,
        compare_image,
        demo_hair,
        demo_stroke,
    )
    from hairbot.hair.render import PATH_COLOR, TOOL_COLOR
    from hairbot.head import default_head

    hair = demo_hair("cpu-small", strands=20, vertices=8)
    stroke = demo_stroke(default_head())
    after = hair.positions.copy()
    after[:5, 2:] += [0.0, -0.02, 0.0]
    moved = np.zeros(20, dtype=bool)
    moved[:5] = True
    size = (200, 240)
    image = compare_image(hair.positions, after, stroke, 3.0, moved, "title", views=("front", "side"), size=size)
    bar = 24
    assert image.shape[1] == 2 * size[0]
    title, before_bar = image[:bar], image[bar : 2 * bar]
    after_bar = image[2 * bar + size[1] : 3 * bar + size[1]]
    for strip in (title, before_bar, after_bar):  # white bars with dark text in them
        dark = (strip < 80).all(-1)
        assert 30 < dark.sum() < 0.5 * dark.size and (strip == 255).all(-1).mean() > 0.5
    assert not np.array_equal(before_bar, after_bar)  # "before: ..." and "after: ..." differ
    body = image[bar:].astype(int)

    def has(colour, count=30):
        return (np.abs(body - colour).sum(-1) < 10).sum() > count

    assert has(PATH_COLOR) and has(TOOL_COLOR) and has(_MOVED_COLOR)
    legend = image[3 * bar + 2 * size[1] :].astype(int)
    for colour in (PATH_COLOR, TOOL_COLOR, _MOVED_COLOR):
        assert (np.abs(legend - colour).sum(-1) < 10).sum() > 100, colour


def test_hairbot_sim_rejects_an_unknown_preset_in_one_line(tmp_path):
    cmd = [sys.executable, "-m", "hairbot.cli", "sim", "--preset", "nope", "--out", str(tmp_path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "unknown simulator preset 'nope'; valid: paper, cpu-small" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
