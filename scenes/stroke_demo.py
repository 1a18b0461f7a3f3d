"""One comb stroke on one hairstyle: plan (IK + Ruckig + safety), execute with the arm in the coupled
MuJoCo + Warp scene, write before/after renders (and an MP4 with --video-fps). Prints the summary (JSON) on
stdout; the progress bar and any logs go to stderr.

    MUJOCO_GL=egl python scenes/stroke_demo.py --out out/stroke_demo
    MUJOCO_GL=egl python scenes/stroke_demo.py --style long_straight_side --device cuda:0 --video-fps 20 --out out/v
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from hairbot.commands.args import (  # noqa: E402
    add_verbose_argument,
    check_count,
    check_device,
    check_output_dir,
    configure_warp_output,
    run_script,
)
from hairbot.demos.arm_stroke import StrokeDemoConfig, run_stroke_demo  # noqa: E402
from hairbot.errors import ConfigError  # noqa: E402


def main() -> int:
    defaults = StrokeDemoConfig()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--style", default=defaults.style, help=f"hairstyle preset (default {defaults.style})")
    p.add_argument("--strands", type=int, default=defaults.strands)
    p.add_argument("--vertices", type=int, default=defaults.vertices)
    p.add_argument("--stroke", type=Path, default=defaults.stroke, help="stroke file (JSON, head frame)")
    p.add_argument("--preset", default=defaults.preset, help="hair solver preset: cpu-small | paper")
    p.add_argument("--device", default=defaults.device, help="Warp device of the hair: cpu | cuda:0")
    p.add_argument("--video-fps", type=float, default=0.0, help="> 0: also write stroke.mp4 at this rate")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    add_verbose_argument(p)
    a = p.parse_args()
    configure_warp_output(a.verbose)
    cfg = StrokeDemoConfig(
        style=a.style,
        strands=a.strands,
        vertices=a.vertices,
        stroke=a.stroke,
        preset=a.preset,
        device=a.device,
        video_fps=a.video_fps,
        progress=not a.no_progress,
    )
    check_count(a.strands, "--strands", 1)
    check_count(a.vertices, "--vertices", 2)
    if not a.video_fps >= 0:
        raise ConfigError(f"--video-fps: expected frames per simulated second >= 0 (0: no video), got {a.video_fps}")
    check_output_dir(a.out)
    cfg.validate()
    check_device(a.device)
    print(json.dumps(run_stroke_demo(cfg, a.out), indent=1))
    return 0


if __name__ == "__main__":
    run_script(main)
