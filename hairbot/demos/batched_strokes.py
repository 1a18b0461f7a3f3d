"""The demo behind `scenes/batched_strokes.py`: B worlds, each arm combing its own random scalp stroke."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairbot.hair.render import render_strands, save_png, tile
from hairbot.hair.styles import make_hairstyle
from hairbot.stroke import scalp_stroke


@dataclass(kw_only=True)
class BatchedDemoConfig:
    worlds: int = 4
    style: str = "short_crop"
    strands: int = 100
    vertices: int = 16
    device: str = "cpu"
    seed: int = 0
    """Seeds the strokes: each world combs between two random directions over the top of the head."""


def plan_random_strokes(head, q0: np.ndarray, count: int, rng: np.random.Generator, max_tries: int = 200) -> list:
    """Checked plans of `count` strokes between random directions over the top of the head; strokes the arm
    cannot reach or that break a safety rule are redrawn."""
    from hairbot.errors import SafetyViolation, UnreachablePose
    from hairbot.robot import plan_stroke

    plans = []
    for _ in range(max_tries):
        a, b = rng.normal(size=(2, 3)) * [0.5, 0.4, 0.1] + [0.3, 0.0, 1.0]
        try:
            plans.append(plan_stroke(scalp_stroke(head, a, b, poses=6), q0))
        except (UnreachablePose, SafetyViolation):
            continue
        if len(plans) == count:
            return plans
    raise RuntimeError(f"only {len(plans)} of {count} random strokes were reachable in {max_tries} tries")


def run_batched_demo(cfg: BatchedDemoConfig, out: Path) -> dict:
    from hairbot.scene.batched import BatchedHairScene

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hair = make_hairstyle(cfg.style, num_strands=cfg.strands, num_vertices=cfg.vertices, seed=0)
    scene = BatchedHairScene(hair, cfg.worlds, device=cfg.device)
    rng = np.random.default_rng(cfg.seed)
    q0 = scene.arm_qpos()[0]
    plans = plan_random_strokes(scene.solver.head, q0, cfg.worlds, rng)
    duration = max(p.t[-1] for p in plans)
    steps = int(np.ceil(duration / scene.dt))
    start = time.perf_counter()
    for k in range(steps):
        t = (k + 1) * scene.dt
        targets = np.stack([[np.interp(min(t, p.t[-1]), p.t, p.q[:, j]) for j in range(6)] for p in plans])
        scene.step(targets)
    wall = time.perf_counter() - start
    final = scene.hair_positions()
    images = [render_strands(final[b], view="side", size=(240, 240)) for b in range(cfg.worlds)]
    save_png(out / "hair_after.png", tile(images, columns=min(cfg.worlds, 4)))
    moved = np.linalg.norm(final - hair.positions[None], axis=-1).max(-1)
    summary = {
        "worlds": cfg.worlds,
        "device": cfg.device,
        "steps": steps,
        "wall_s": wall,
        "world_steps_per_s": cfg.worlds * steps / wall,
        "strands_moved_over_5mm_per_world": (moved > 0.005).sum(axis=1).tolist(),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
