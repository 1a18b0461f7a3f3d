"""The simulator demo behind `hairbot sim`: a procedural hairstyle, a stroke over the +x (subject's right) side of the
scalp, renders before and after, and the physical checks in `summary.json`.

By default (`steps=None`) it runs the whole stroke and then `settle_s` more seconds without the comb, so the
"after" picture shows combed hair at rest. `compare.png` puts before and after one above the other, labelled,
with the comb's tip path, the comb itself and the strands the stroke moved highlighted.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairbot.errors import ConfigError, require
from hairbot.sim.config import PRESET_SIZES, SimConfig
from hairbot.sim.rollout import run_stroke
from hairbot.sim.solver import HairSolver
from hairbot.stroke import Stroke, scalp_stroke

DEMO_STROKE_DIRECTIONS = (np.array([0.75, 0.55, 0.9]), np.array([0.75, -0.8, 0.45]))
"""Start and end of the demo stroke, as directions from the cranium centre: over the +x side, front to back."""
DEFAULT_SETTLE_S = 2.0
"""Time the default run goes on after the stroke, s: long enough for cpu-small's combed strands to fall back to
rest."""
MOVED_M = 0.005
"""A strand whose farthest vertex moved more than this "moved" (summary's strands_moved_over_5mm, the picture's
highlight)."""
COMPARE_VIEWS = ("front", "side", "top")
"""Views of compare.png: the stroke runs over the +x side, which `side` looks at."""
_MOVED_COLOR = (236, 132, 20)
_STILL_COLOR = (120, 84, 58)


@dataclass(kw_only=True)
class DemoConfig:
    preset: str = "cpu-small"
    """Simulator preset."""
    style: str | None = None
    """Hairstyle preset; None takes the first training style."""
    steps: int | None = None
    """Simulation steps (`dt` each); None: the stroke's duration plus `settle_s` (`demo_steps`)."""
    settle_s: float = DEFAULT_SETTLE_S
    """With steps None: seconds simulated after the stroke has ended (the whole run without a stroke)."""
    stroke: bool = True
    """Comb through the hair (False: the hair only rests)."""
    device: str = "cpu"
    strands: int | None = None
    """Strand count; None: the preset's."""
    vertices: int | None = None
    """Vertices per strand; None: the preset's."""
    seed: int = 0
    progress: bool = False
    """Show a progress bar (tqdm, on stderr)."""

    def validate(self) -> "DemoConfig":
        require(self, self.steps is None or self.steps >= 1, "steps", ">= 1 (or None: the stroke plus settle_s)")
        require(self, math.isfinite(self.settle_s) and self.settle_s >= 0.0, "settle_s", ">= 0 s")
        require(self, self.strands is None or self.strands >= 1, "strands", ">= 1 (or None: the preset's)")
        require(self, self.vertices is None or self.vertices >= 2, "vertices", ">= 2 (or None: the preset's)")
        SimConfig.preset(self.preset)
        from hairbot.hair.styles import TRAIN_STYLES, style_config

        strands, vertices = _sizes(self.preset, self.strands, self.vertices)
        style_config(self.style or TRAIN_STYLES[0], num_strands=strands, num_vertices=vertices, seed=self.seed)
        return self


def demo_stroke(head) -> Stroke:
    return scalp_stroke(head, *DEMO_STROKE_DIRECTIONS)


def demo_steps(stroke: Stroke | None, dt: float, settle_s: float = DEFAULT_SETTLE_S) -> int:
    """Steps of `dt` s that run the whole stroke (none without one) and then `settle_s` more seconds."""
    stroke_steps = 0 if stroke is None else int(math.ceil(stroke.duration_s / dt - 1e-9))
    return max(1, stroke_steps + int(round(settle_s / dt)))


def _sizes(preset: str, strands: int | None, vertices: int | None) -> tuple[int, int]:
    preset_strands, preset_vertices = PRESET_SIZES.get(preset, PRESET_SIZES["cpu-small"])
    return (preset_strands if strands is None else strands), (preset_vertices if vertices is None else vertices)


def demo_hair(
    preset: str, style: str | None = None, strands: int | None = None, vertices: int | None = None, seed: int = 0
):
    """The demo's procedural hairstyle (`Strands`) at a simulator preset's size; `strands` / `vertices`
    override it (None: the preset's), style None takes the first training style."""
    from hairbot.hair.styles import TRAIN_STYLES, make_hairstyle

    if (strands is not None and strands < 1) or (vertices is not None and vertices < 2):
        raise ConfigError(f"demo_hair: expected strands >= 1 and vertices >= 2, got {strands} and {vertices}")
    num_strands, num_vertices = _sizes(preset, strands, vertices)
    return make_hairstyle(style or TRAIN_STYLES[0], num_strands=num_strands, num_vertices=num_vertices, seed=seed)


def run_demo(cfg: DemoConfig, out: Path) -> dict:
    from tqdm import tqdm

    from hairbot.hair.io import save_hair
    from hairbot.hair.render import render_views, save_png
    from hairbot.hair.strands import Strands

    cfg.validate()
    sim_cfg = SimConfig.preset(cfg.preset)
    hair = demo_hair(cfg.preset, cfg.style, cfg.strands, cfg.vertices, cfg.seed)
    style = hair.style
    solver = HairSolver(hair.positions, sim_cfg, twist_gap=hair.twist_gap, device=cfg.device)
    stroke = demo_stroke(solver.head) if cfg.stroke else None
    steps = cfg.steps if cfg.steps is not None else demo_steps(stroke, sim_cfg.dt, cfg.settle_s)
    with tqdm(total=steps, desc="sim", unit="step", disable=not cfg.progress, file=sys.stderr) as bar:
        report = run_stroke(solver, stroke, steps, check_every=5, on_step=lambda k, s: bar.update(1))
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
    header = (
        f"hairbot sim: {style}, {cfg.preset}, {hair.positions.shape[0]} strands x {hair.positions.shape[1]} "
        f"vertices, {steps} steps on {cfg.device}"
    )
    save_png(
        out / "compare.png", compare_image(hair.positions, final, stroke, steps * sim_cfg.dt, moved > MOVED_M, header)
    )
    summary = {
        "style": style,
        "preset": cfg.preset,
        "device": cfg.device,
        "strands": int(hair.positions.shape[0]),
        "vertices": int(hair.positions.shape[1]),
        **report.as_dict(),
        "strands_moved_over_5mm": int((moved > MOVED_M).sum()),
        "stroke": stroke is not None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def compare_image(
    before: np.ndarray,
    after: np.ndarray,
    stroke: Stroke | None,
    t_after: float,
    moved: np.ndarray,
    title: str = "",
    views: tuple[str, ...] = COMPARE_VIEWS,
    size: tuple[int, int] = (260, 320),
) -> np.ndarray:
    """Before (t = 0) above after (t = `t_after` s), each row labelled, in `views`: the strands `moved` ([S]
    bool) highlighted in both rows, the comb's tip path drawn with its direction, the comb at its first pose
    in "before" and where it is at `t_after` in "after" (faded at its last pose if the stroke has ended), and a
    legend. before, after [S, N, 3] m. -> RGB uint8."""
    from hairbot.hair.render import (
        PATH_COLOR,
        TOOL_COLOR,
        add_title,
        draw_path,
        draw_tool,
        label,
        legend,
        render_strands,
    )

    colors = np.where(np.asarray(moved, dtype=bool)[:, None], _MOVED_COLOR, _STILL_COLOR).astype(np.uint8)
    if stroke is None:
        after_text = f"after: t = {t_after:.2f} s, at rest (no comb)"
    elif t_after < stroke.duration_s:
        after_text = (
            f"after: t = {t_after:.2f} s, mid-stroke ({t_after:.2f} of {stroke.duration_s:.2f} s; the "
            f"hair has not settled)"
        )
    else:
        after_text = (
            f"after: t = {t_after:.2f} s (stroke 0 - {stroke.duration_s:.2f} s, then "
            f"{t_after - stroke.duration_s:.2f} s at rest)"
        )
    rows = []
    for positions, text, t in ((before, "before: t = 0 s", 0.0), (after, after_text, t_after)):
        panels = []
        for view in views:
            panel = render_strands(positions, view=view, size=size, color_by=colors)
            if stroke is not None:
                draw_path(panel, stroke.tips, view=view)
                if t <= stroke.duration_s:
                    tip, axis = stroke.at(t)
                    draw_tool(panel, tip, axis, view=view)
                else:
                    faded = tuple(int(0.45 * c + 0.55 * 255) for c in TOOL_COLOR)
                    draw_tool(panel, stroke.tips[-1], stroke.axes[-1], view=view, color=faded)
            label(panel, view)
            panels.append(panel)
        rows.append(add_title(np.concatenate(panels, axis=1), text))
    image = np.concatenate(rows, axis=0)
    items = [
        (_MOVED_COLOR, f"{int(np.count_nonzero(moved))} strands moved > {MOVED_M * 1000:.0f} mm"),
        (_STILL_COLOR, "other strands"),
    ]
    if stroke is not None:
        comb = "comb (red: tip; pale: lifted off)" if t_after > stroke.duration_s else "comb (red: tip)"
        items = [(PATH_COLOR, "comb tip path (dot: start, arrow: end)"), (TOOL_COLOR, comb)] + items
    image = np.concatenate([image, legend(items, image.shape[1])], axis=0)
    return add_title(image, title) if title else image
