"""The simulator demo behind `hairbot sim`: a procedural hairstyle, a stroke over the +x (subject's right) side of the
scalp, renders before and after, and the physical checks in `summary.json`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairbot.errors import ConfigError
from hairbot.sim.config import PRESET_SIZES, SimConfig
from hairbot.sim.rollout import run_stroke
from hairbot.sim.solver import HairSolver
from hairbot.stroke import Stroke, scalp_stroke

DEMO_STROKE_DIRECTIONS = (np.array([0.75, 0.55, 0.9]), np.array([0.75, -0.8, 0.45]))
"""Start and end of the demo stroke, as directions from the cranium centre: over the +x side, front to back."""


@dataclass(kw_only=True)
class DemoConfig:
    preset: str = "cpu-small"
    """Simulator preset."""
    style: str | None = None
    """Hairstyle preset; None takes the first training style."""
    steps: int = 200
    """Simulation steps."""
    stroke: bool = True
    """Comb through the hair (False: the hair only rests)."""
    device: str = "cpu"
    strands: int | None = None
    vertices: int | None = None
    seed: int = 0

    def validate(self) -> "DemoConfig":
        if self.steps < 1:
            raise ConfigError(f"DemoConfig.steps: expected >= 1, got {self.steps}")
        SimConfig.preset(self.preset)
        return self


def demo_stroke(head) -> Stroke:
    return scalp_stroke(head, *DEMO_STROKE_DIRECTIONS)


def demo_hair(preset: str, style: str | None = None, strands: int | None = None, vertices: int | None = None,
              seed: int = 0):
    """The demo's procedural hairstyle (`Strands`) at a simulator preset's size; `strands` / `vertices`
    override it, style None takes the first training style."""
    from hairbot.hair.styles import TRAIN_STYLES, make_hairstyle

    preset_strands, preset_vertices = PRESET_SIZES.get(preset, PRESET_SIZES["cpu-small"])
    return make_hairstyle(style or TRAIN_STYLES[0], num_strands=strands or preset_strands,
                          num_vertices=vertices or preset_vertices, seed=seed)


def run_demo(cfg: DemoConfig, out: Path) -> dict:
    from hairbot.hair.io import save_hair
    from hairbot.hair.strands import Strands
    from hairbot.hair.render import render_views, save_png
    cfg.validate()
    sim_cfg = SimConfig.preset(cfg.preset)
    hair = demo_hair(cfg.preset, cfg.style, cfg.strands, cfg.vertices, cfg.seed)
    style = hair.style
    solver = HairSolver(hair.positions, sim_cfg, twist_gap=hair.twist_gap, device=cfg.device)
    stroke = demo_stroke(solver.head) if cfg.stroke else None
    report = run_stroke(solver, stroke, cfg.steps, check_every=5)
    final = solver.positions("head")[0]

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_hair(hair, out / "initial.npz")
    save_hair(Strands(positions=final, style=style, twist_gap=hair.twist_gap), out / "final.npz")
    save_png(out / "initial.png", render_views(hair.positions))
    save_png(out / "final.png", render_views(final))
    if stroke is not None:
        stroke.save(out / "stroke.json")
    moved = np.linalg.norm(final - hair.positions, axis=-1).max(axis=-1)
    summary = {
        "style": style,
        "preset": cfg.preset,
        "device": cfg.device,
        "strands": int(hair.positions.shape[0]),
        "vertices": int(hair.positions.shape[1]),
        **report.as_dict(),
        "strands_moved_over_5mm": int((moved > 0.005).sum()),
        "stroke": stroke is not None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
