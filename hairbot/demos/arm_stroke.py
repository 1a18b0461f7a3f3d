"""The scene demos behind `scenes/*.py`: a planned comb stroke executed by the arm in the coupled scene."""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairbot.errors import require
from hairbot.hair.render import save_png
from hairbot.hair.styles import make_hairstyle
from hairbot.stroke import Stroke

MOVED_M = 0.005
"""summary's strands_moved_over_5mm: strands whose farthest vertex moved more than this."""


@dataclass(kw_only=True)
class StrokeDemoConfig:
    style: str = "short_crop"
    """Hairstyle preset."""
    strands: int = 150
    vertices: int = 24
    stroke: Path = Path(__file__).resolve().parents[2] / "scenes" / "strokes" / "example_stroke.json"
    """Stroke file (head frame)."""
    preset: str = "cpu-small"
    """Hair solver preset."""
    device: str = "cpu"
    cameras: tuple[str, ...] = ("front", "side")
    width: int = 480
    height: int = 360
    video_fps: float = 0.0
    """> 0: also write `stroke.mp4` from the first camera at this many frames per simulated second."""
    seed: int = 0
    progress: bool = False
    """Show a progress bar of the coupled steps (tqdm, on stderr)."""

    def validate(self) -> "StrokeDemoConfig":
        """Every option checked before any work (ConfigError / StrokeError naming the problem)."""
        from hairbot.hair.styles import style_config
        from hairbot.sim.config import SimConfig

        require(self, self.strands >= 1, "strands", "an integer >= 1")
        require(self, self.vertices >= 2, "vertices", "an integer >= 2")
        require(self, len(self.cameras) >= 1, "cameras", "at least one camera name")
        require(self, self.width >= 16 and self.height >= 16, "width", "width and height >= 16 px")
        require(self, math.isfinite(self.video_fps) and self.video_fps >= 0.0, "video_fps", ">= 0 (0: no video)")
        style_config(self.style, num_strands=self.strands, num_vertices=self.vertices, seed=self.seed)
        SimConfig.preset(self.preset)
        Stroke.load(self.stroke)
        return self


def run_stroke_demo(cfg: StrokeDemoConfig, out: Path) -> dict:
    """Plan the stroke from the arm's home pose, execute it in the scene, write before/after images."""
    import cv2
    from tqdm import tqdm

    from hairbot.executors.sim import SimExecutor
    from hairbot.robot import plan_stroke
    from hairbot.scene.hair_scene import HairScene
    from hairbot.scene.render import SceneRenderer
    from hairbot.sim.config import SimConfig

    cfg.validate()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hair = make_hairstyle(cfg.style, num_strands=cfg.strands, num_vertices=cfg.vertices, seed=cfg.seed)
    scene = HairScene(hair, SimConfig.preset(cfg.preset), device=cfg.device)
    renderer = SceneRenderer(scene, cfg.width, cfg.height)

    def snapshot() -> np.ndarray:
        return np.concatenate([renderer.render(c) for c in cfg.cameras], axis=1)

    save_png(out / "before.png", snapshot())
    checked = plan_stroke(Stroke.load(cfg.stroke), scene.arm_qpos)
    video = None
    if cfg.video_fps > 0:
        path = str(out / "stroke.mp4")
        video = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), cfg.video_fps, (cfg.width, cfg.height))
    every = max(1, int(round(1.0 / (cfg.video_fps * scene.dt)))) if video is not None else 0

    bar = tqdm(
        total=int(np.ceil(checked.t[-1] / scene.dt)),
        desc="stroke",
        unit="step",
        disable=not cfg.progress,
        file=sys.stderr,
    )

    def record(k: int) -> None:
        bar.update(1)
        if video is not None and (k + 1) % every == 0:
            video.write(renderer.render(cfg.cameras[0])[:, :, ::-1])

    start = time.perf_counter()
    executor = SimExecutor(scene, on_step=record)
    try:
        result = executor.execute(checked)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    if video is not None:
        video.release()
    save_png(out / "after.png", snapshot())
    force = np.linalg.norm(result.data["hair_force_n"], axis=1)
    moved = np.linalg.norm(scene.hair_positions() - hair.positions, axis=-1).max(axis=-1)
    summary = {
        "style": cfg.style,
        "trajectory_s": float(checked.t[-1]),
        "mujoco_steps": len(force),
        "wall_s": wall,
        "coupled_steps_per_s": len(force) / wall,
        "max_hair_force_n": float(force.max()),
        "strands_moved_over_5mm": int((moved > MOVED_M).sum()),
        "completed": result.completed,
        "checks": {c["rule"]: c["passed"] for c in checked.report.to_json()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    renderer.close()
    return summary
