"""The closed-loop demo behind `hairbot demo`: mess a hairstyle, comb it back toward its neat state with MPPI.

One `hairbot.planning.episode` (default: bob_fringe, the medium case) on the CPU defaults (the episode's
module docstring has the loop), sized to finish within about 5 minutes on two cores: 100 strands x 16
vertices, the simulator as the planner's model (exact; until the learned cpu-small model ships), and MPPI at
`DEMO_MPPI` (the paper's 48 samples over a two-step horizon would take about 8 times as long per step). It
writes into the output folder:

    episode.json   `EpisodeResult.to_json()`: relative_error (list, the initial 1.0 first), success, threshold,
                   strokes (each executed stroke in the stroke-file format, {"frame": "head", "poses": [...]}),
                   plan_wall_s (list), cd_strand_m, plans (parameters, predicted cost), mess_strokes, the
                   settings that ran (MPPI, action bounds, sizes, case)
    episode.png    the goal, the initial state, every step and the final state (front, side, back), the strands
                   more than 5 mm from their neat place highlighted, each state's stroke drawn
    error.png      the relative error per step against the success threshold
    strands.npz    the goal, initial and each step's strands (and the model's predicted ones), [.., S, N, 3] m head
                   frame (`hairbot.viewer.episode_source`): `hairbot view OUT` plays the episode back
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hairbot.errors import require
from hairbot.planning.actions import ActionConfig
from hairbot.planning.cases import CASES
from hairbot.planning.episode import EpisodeConfig, EpisodeResult
from hairbot.planning.mppi import MPPIConfig
from hairbot.planning.planner import PlannerConfig

DEMO_MPPI = MPPIConfig(num_samples=12, horizon=1, iterations=1)
"""The demo's MPPI: 12 samples, a one-step horizon, one update (each sample is a simulator rollout)."""
DEMO_ACTIONS = ActionConfig(speed_m_s=(0.08, 0.12))
"""The planner's stroke bounds with the faster half of the speeds (shorter rollouts and executions)."""
MOVED_M = 0.005
"""A strand with a vertex farther than this from its neat place is drawn highlighted."""
VIEWS = ("front", "side", "back")
_MOVED_COLOR = (236, 132, 20)
_NEAT_COLOR = (120, 84, 58)
_MESS_COLOR = (200, 40, 160)


@dataclass(kw_only=True)
class ClosedLoopDemoConfig:
    """`hairbot demo`'s options."""

    style: str = "bob_fringe"
    """Hairstyle preset."""
    case: str = "medium"
    """easy | medium | hard (`hairbot.planning.cases`)."""
    seed: int = 0
    device: str = "cpu"
    """Warp device of the scene and the simulator dynamics."""
    method: str = "mppi"
    """The planner: mppi | rule_based (`EpisodeConfig.method`)."""
    perception: str = "oracle"
    """oracle | estimated (`EpisodeConfig.perception`)."""
    views: int = 8
    """Views of the estimated perception."""
    guided: int = 0
    """MPPI samples seeded by the rule-based planner's candidates (`EpisodeConfig.guided`)."""
    dynamics: str = "simulator"
    """simulator | identity | learned (MPPI's model)."""
    model: str = "cpu-small"
    """With dynamics "learned": the weights (`EpisodeConfig.model`)."""
    preset: str = EpisodeConfig.preset
    """Simulator preset of the scene's hair and of the simulator dynamics (`EpisodeConfig.preset`)."""
    gravity: str = EpisodeConfig.gravity_mode
    """The hair's gravity: "always" (the paper's, the hairstyle settled under it first) | "off"
    (`EpisodeConfig.gravity_mode`)."""
    steps: int = 6
    """Planning steps at most (the paper's budget is 15; fewer keeps the demo within ~5 minutes)."""
    strands: int = 100
    vertices: int = 16
    mppi: MPPIConfig = field(default_factory=lambda: DEMO_MPPI)
    actions: ActionConfig = field(default_factory=lambda: DEMO_ACTIONS)
    progress: bool = False
    """A progress bar per step (tqdm, on stderr)."""

    def validate(self) -> "ClosedLoopDemoConfig":
        require(self, self.case in CASES, "case", f"one of {', '.join(CASES)}")
        require(self, self.steps >= 1, "steps", "an integer >= 1")
        self.episode().validate()
        return self

    def episode(self) -> EpisodeConfig:
        return EpisodeConfig(
            style=self.style,
            case=self.case,
            seed=self.seed,
            strands=self.strands,
            vertices=self.vertices,
            device=self.device,
            method=self.method,
            guided=self.guided,
            perception=self.perception,
            perception_views=self.views,
            dynamics=self.dynamics,
            model=self.model,
            preset=self.preset,
            gravity_mode=self.gravity,
            max_steps=self.steps,
            planner=PlannerConfig(mppi=self.mppi, actions=self.actions),
        )


def run_closed_loop_demo(cfg: ClosedLoopDemoConfig, out: Path) -> dict:
    """Run the episode, write episode.json / episode.png / error.png into `out`; the summary (JSON-ready)."""
    from tqdm import tqdm

    from hairbot.hair.render import save_png
    from hairbot.planning.episode import Episode
    from hairbot.viewer.episode_source import save_episode_strands

    cfg.validate()
    episode = Episode(cfg.episode())
    with tqdm(total=cfg.steps, desc="demo", unit="step", disable=not cfg.progress, file=sys.stderr) as bar:
        bar.set_postfix_str(f"messing: {episode.case.strokes} stroke(s)")
        episode.mess()
        bar.set_postfix_str("relative error 1.000")
        while not episode.done:
            step = episode.step()
            if step is not None:
                bar.update(1)
                bar.set_postfix_str(f"relative error {step.relative_error:.3f}")
    result = episode.result()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    document = result.to_json()
    (out / "episode.json").write_text(json.dumps(document, indent=1))
    save_episode_strands(result, out)  # strands.npz: what `hairbot view` plays back
    save_png(out / "episode.png", episode_image(result))
    save_png(out / "error.png", error_image(result.relative_error, result.threshold, _title(result)))
    keep = ("style", "case", "seed", "method", "dynamics", "threshold", "success", "stopped", "steps", "relative_error")
    summary = {k: document[k] for k in keep}
    summary.update(
        final_relative_error=document["final_relative_error"],
        plan_wall_s=document["plan_wall_s"],
        mess_wall_s=document["mess_wall_s"],
        wall_s=document["wall_s"],
        mppi=document["settings"]["mppi"],
        out=str(out),
    )
    return summary


def _title(result: EpisodeResult) -> str:
    c = result.config
    verdict = "success" if result.success else "no success"
    return (
        f"hairbot demo: {c.style}, {c.case} case, {_planner_label(c)}, {len(result.steps)} step(s): relative "
        f"error {result.relative_error[-1]:.3f} ({verdict}, threshold {result.threshold:.2f})"
    )


def _planner_label(c: EpisodeConfig) -> str:
    return "rule-based planner" if c.method == "rule_based" else f"MPPI, {c.dynamics} dynamics"


# ------------------------------------------------------------------------------------------------ pictures
def episode_image(result: EpisodeResult, size: tuple[int, int] = (150, 190), columns: int = 2) -> np.ndarray:
    """The episode as a strip of labelled panels (goal, initial, each step, final), each the strands in
    `VIEWS` with the strands farther than `MOVED_M` from their neat place highlighted and the panel's stroke
    (the messing strokes for the initial state, the executed one for a step) drawn. -> RGB uint8."""
    from hairbot.hair.render import add_title, legend, tile

    goal = result.goal_strands
    panels = [_panel(goal, goal, [], "goal: the neat hairstyle", size)]
    count = len(result.mess_strokes)
    panels.append(
        _panel(
            result.initial_strands,
            goal,
            result.mess_strokes,
            f"initial: messed by {count} stroke(s) against the flow, error 1.000",
            size,
            _MESS_COLOR,
        )
    )
    for step in result.steps:
        text = f"step {step.index}: relative error {step.relative_error:.3f}"
        panels.append(_panel(step.strands, goal, [step.plan.stroke], text, size))
    verdict = "success" if result.success else f"stopped: {result.stopped.split(':')[0]}"
    panels.append(_panel(result.final_strands, goal, [], f"final: {result.relative_error[-1]:.3f} ({verdict})", size))
    sheet = tile(panels, columns)
    items = [
        (_MOVED_COLOR, f"strands > {MOVED_M * 1000:.0f} mm from their neat place"),
        (_NEAT_COLOR, "other strands"),
        (_MESS_COLOR, "messing strokes"),
        ((20, 110, 235), "executed stroke (dot: start, arrow: end)"),
    ]
    sheet = np.concatenate([sheet, legend(items, sheet.shape[1])], axis=0)
    return add_title(sheet, _title(result))


def _panel(strands, goal, strokes, text, size, path_color=None) -> np.ndarray:
    from hairbot.hair.render import PATH_COLOR, add_title, draw_path, label, render_strands

    moved = np.linalg.norm(strands - goal, axis=-1).max(axis=-1) > MOVED_M
    colors = np.where(moved[:, None], _MOVED_COLOR, _NEAT_COLOR).astype(np.uint8)
    views = []
    for view in VIEWS:
        image = render_strands(strands, view=view, size=size, color_by=colors)
        for stroke in strokes:
            draw_path(image, stroke.tips, view=view, color=path_color or PATH_COLOR)
        label(image, view)
        views.append(image)
    return add_title(np.concatenate(views, axis=1), text)


def error_image(errors: list[float], threshold: float, title: str = "", size: tuple[int, int] = (560, 320)):
    """The relative error per step (step 0: the initial state, 1.0) as a line plot with the success threshold
    dashed, drawn with OpenCV. -> RGB uint8."""
    import cv2

    from hairbot.hair.render import add_title

    w, h = size
    left, right, top, bottom = 58, 44, 16, 44
    image = np.full((h, w, 3), 255, np.uint8)
    y_max = max(1.2, 1.05 * max(errors))
    n = max(1, len(errors) - 1)

    def px(i: float, e: float) -> tuple[int, int]:
        x = left + (w - left - right) * i / n
        y = top + (h - top - bottom) * (1.0 - e / y_max)
        return int(round(x)), int(round(y))

    dark, grid, font = (40, 40, 40), (225, 225, 225), cv2.FONT_HERSHEY_SIMPLEX
    for k in range(int(y_max / 0.2) + 1):  # horizontal grid every 0.2
        y = px(0, 0.2 * k)[1]
        cv2.line(image, (left, y), (w - right, y), grid, 1)
        cv2.putText(image, f"{0.2 * k:.1f}", (left - 36, y + 4), font, 0.4, dark, 1, cv2.LINE_AA)
    for i in range(len(errors)):
        x = px(i, 0)[0]
        cv2.putText(image, str(i), (x - 4, h - bottom + 16), font, 0.4, dark, 1, cv2.LINE_AA)
    cv2.line(image, px(0, 0), (w - right, px(0, 0)[1]), dark, 1)
    cv2.line(image, (left, top), px(0, 0), dark, 1)
    y = px(0, threshold)[1]
    for x in range(left, w - right, 12):  # dashed threshold
        cv2.line(image, (x, y), (min(x + 6, w - right), y), (210, 40, 40), 2)
    cv2.putText(image, f"success below {threshold:.2f}", (left + 8, y - 6), font, 0.42, (210, 40, 40), 1)
    points = [px(i, e) for i, e in enumerate(errors)]
    cv2.polylines(image, [np.array(points, np.int32).reshape(-1, 1, 2)], False, (20, 110, 235), 2, cv2.LINE_AA)
    for p, e in zip(points, errors):
        cv2.circle(image, p, 4, (20, 110, 235), -1, cv2.LINE_AA)
        cv2.putText(image, f"{e:.2f}", (p[0] + 5, p[1] - 7), font, 0.38, dark, 1, cv2.LINE_AA)
    cv2.putText(image, "step (0: initial)", (w // 2 - 50, h - 8), font, 0.45, dark, 1, cv2.LINE_AA)
    image = add_title(image, "relative error CD_strand(current, goal) / CD_strand(initial, goal)")
    return add_title(image, title) if title else image
