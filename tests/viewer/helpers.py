"""Small inputs for the viewer tests, written without running the simulator: a `hairbot sim`-like folder
(a procedural hairstyle, the same hair moved on the stroke's side, a stroke), an episode folder and a run log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

STYLE = "long_straight_middle"
STRANDS, VERTICES = 60, 12


def stroke():
    """A 10 cm stroke over the +x side of the scalp, front to back (head frame)."""
    from hairbot.stroke import Stroke

    tips = np.stack([np.full(12, 0.085), np.linspace(0.05, -0.05, 12), np.full(12, 0.09)], axis=1)
    axes = np.tile([0.7, 0.0, 0.7], (12, 1))
    return Stroke(tips=tips, axes=axes, duration_s=1.0)


def hair() -> np.ndarray:
    """[S, N, 3] m, the procedural hairstyle."""
    from hairbot.hair.styles import make_hairstyle

    return make_hairstyle(STYLE, num_strands=STRANDS, num_vertices=VERTICES).positions


def moved(initial: np.ndarray) -> np.ndarray:
    """The hair with the +x side's strands pushed 1 cm back (-y), more toward the tips."""
    final = initial.copy()
    side = initial[:, 0, 0] > 0.0
    final[side] += np.linspace(0.0, 0.01, initial.shape[1])[:, None] * np.array([0.0, -1.0, 0.0])
    return final


def write_sim_run(folder: Path) -> Path:
    """A `hairbot sim --out` folder: initial.npz, final.npz, stroke.json, summary.json."""
    from hairbot.hair.io import save_hair
    from hairbot.hair.strands import Strands

    initial = hair()
    folder.mkdir(parents=True, exist_ok=True)
    save_hair(Strands(positions=initial, style=STYLE), folder / "initial.npz")
    save_hair(Strands(positions=moved(initial), style=STYLE), folder / "final.npz")
    stroke().save(folder / "stroke.json")
    summary = {"style": STYLE, "strands": STRANDS, "vertices": VERTICES, "strands_moved_over_5mm": 20}
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def write_episode(folder: Path, with_strands: bool = False, steps: int = 2) -> Path:
    """An episode folder (episode.json as `hairbot demo` writes it, trimmed); with_strands adds strands.npz."""
    s = stroke().to_json()
    doc = {
        "style": STYLE,
        "case": "easy",
        "success": False,
        "stopped": "max_steps",
        "threshold": 0.9,
        "relative_error": [1.0, 0.8, 0.6][: steps + 1],
        "strokes": [s] * steps,
        "mess_strokes": [s],
        "plans": [{"params": {"speed_m_s": 0.1}, "predicted_cost_m": 0.01, "executed": True}] * steps,
        "settings": {"style": STYLE, "strands": STRANDS, "vertices": VERTICES},
    }
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "episode.json").write_text(json.dumps(doc))
    if with_strands:
        goal = hair()
        initial = moved(goal)
        np.savez(
            folder / "strands.npz",
            goal=goal,
            initial=initial,
            steps=np.stack([initial * 0.5 + goal * 0.5] * steps),
            predicted=np.stack([goal] * steps),
        )
    return folder


def write_run_log(path: Path, samples: int = 5) -> Path:
    """A run log in the executors' layout: header, plan, `samples` state lines, a check and a stop."""
    from hairbot.robot.uf850_constants import HOME_Q

    q = [list(HOME_Q + np.array([0.05 * k, 0, 0, 0, 0, 0])) for k in range(samples)]
    lines = [
        {"t": 0.0, "kind": "header", "format": "hairbot-runlog", "version": 1, "executor": "xarm", "ip": "x"},
        {"t": 0.0, "kind": "plan", "rate_hz": 10, "t_plan": None, "q": q, "passed": True},
        *({"t": 0.1 * k, "kind": "state", "q": qk, "error": 0} for k, qk in enumerate(q)),
        {"t": 0.3, "kind": "check", "rule": "watchdog", "passed": True, "value": 0.001},
        {"t": 0.5, "kind": "stop", "completed": True, "reason": ""},
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(json.dumps(line) for line in lines) + "\n")
    return path
