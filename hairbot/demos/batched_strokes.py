"""The demo behind `scenes/batched_strokes.py`: B worlds, each arm combing its own random scalp stroke."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairbot.errors import ConfigError, require
from hairbot.hair.render import (
    add_title,
    draw_path,
    label,
    render_strands,
    save_png,
    tile,
)
from hairbot.hair.styles import make_hairstyle
from hairbot.stroke import Track, scalp_stroke

MOVED_M = 0.005
"""strands_moved_over_5mm: strands whose farthest vertex moved more than this."""


@dataclass(kw_only=True)
class BatchedDemoConfig:
    worlds: int = 4
    style: str = "short_crop"
    strands: int = 100
    vertices: int = 16
    device: str = "cpu"
    seed: int = 0
    """Seeds the strokes: each world combs between two random directions over the top of the head."""
    progress: bool = False
    """Show a progress bar of the batched steps (tqdm, on stderr)."""

    def validate(self) -> "BatchedDemoConfig":
        """Every option checked before any work (ConfigError naming the problem)."""
        from hairbot.hair.styles import style_config

        require(self, self.worlds >= 1, "worlds", "an integer >= 1")
        require(self, self.strands >= 1, "strands", "an integer >= 1")
        require(self, self.vertices >= 2, "vertices", "an integer >= 2")
        style_config(self.style, num_strands=self.strands, num_vertices=self.vertices, seed=0)
        return self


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
    raise ConfigError(
        f"only {len(plans)} of {count} random strokes were reachable in {max_tries} tries; try another seed"
    )


def run_batched_demo(cfg: BatchedDemoConfig, out: Path) -> dict:
    from tqdm import tqdm

    from hairbot.scene.batched import BatchedHairScene

    cfg.validate()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hair = make_hairstyle(cfg.style, num_strands=cfg.strands, num_vertices=cfg.vertices, seed=0)
    scene = BatchedHairScene(hair, cfg.worlds, device=cfg.device)
    rng = np.random.default_rng(cfg.seed)
    q0 = scene.arm_qpos()[0]
    plans = plan_random_strokes(scene.solver.head, q0, cfg.worlds, rng)
    duration = max(p.t[-1] for p in plans)
    steps = int(np.ceil(duration / scene.dt))
    joint_tracks = [Track(p.t, p.q) for p in plans]
    start = time.perf_counter()
    for k in tqdm(range(steps), desc=f"{cfg.worlds} worlds", unit="step", disable=not cfg.progress, file=sys.stderr):
        t = (k + 1) * scene.dt
        scene.step(np.stack([track.at(t) for track in joint_tracks]))
    wall = time.perf_counter() - start
    final = scene.hair_positions()
    moved = np.linalg.norm(final - hair.positions[None], axis=-1).max(-1)
    counts = (moved > MOVED_M).sum(axis=1)
    sheet = contact_sheet(final, counts, [p.stroke.tips for p in plans], cfg.style)
    save_png(out / "hair_after.png", sheet)
    summary = {
        "worlds": cfg.worlds,
        "device": cfg.device,
        "steps": steps,
        "wall_s": wall,
        "world_steps_per_s": cfg.worlds * steps / wall,
        "strands_moved_over_5mm_per_world": counts.tolist(),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def contact_sheet(final: np.ndarray, moved_counts, tool_paths, style: str) -> np.ndarray:
    """The demo's picture: per world (final [B, S, N, 3] m, head frame) a side and a top view under a label
    "world b: <moved_counts[b]> of S strands moved", with its comb's tip path (tool_paths[b], [T, 3] m) drawn;
    two worlds per row, under a title. -> RGB uint8."""
    images = []
    for b, positions in enumerate(final):
        views = []
        for view in ("side", "top"):
            panel = render_strands(positions, view=view, size=(200, 220))
            draw_path(panel, tool_paths[b], view=view, thickness=1)
            views.append(label(panel, view))
        images.append(
            add_title(
                np.concatenate(views, axis=1),
                f"world {b}: {int(moved_counts[b])} of {positions.shape[0]} strands moved",
                height=20,
            )
        )
    return add_title(
        tile(images, columns=min(len(images), 2)),
        f"{style} after each world's stroke (blue: the comb's tip path, dot: start; moved: > {MOVED_M * 1000:g} mm)",
        scale=0.45,
    )
