"""One comb stroke on one hairstyle: plan (IK + Ruckig + safety), execute with the arm in the coupled
MuJoCo + Warp scene, write before/after renders (and an MP4 with --video-fps).

    MUJOCO_GL=egl python scenes/stroke_demo.py --out out/stroke_demo
    MUJOCO_GL=egl python scenes/stroke_demo.py --style long_straight_side --device cuda:0 --video-fps 20 --out out/v
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from hairbot.demos.arm_stroke import StrokeDemoConfig, run_stroke_demo  # noqa: E402


def main() -> None:
    defaults = StrokeDemoConfig()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--style", default=defaults.style)
    p.add_argument("--strands", type=int, default=defaults.strands)
    p.add_argument("--vertices", type=int, default=defaults.vertices)
    p.add_argument("--stroke", type=Path, default=defaults.stroke)
    p.add_argument("--preset", default=defaults.preset)
    p.add_argument("--device", default=defaults.device)
    p.add_argument("--video-fps", type=float, default=0.0)
    a = p.parse_args()
    cfg = StrokeDemoConfig(style=a.style, strands=a.strands, vertices=a.vertices, stroke=a.stroke, preset=a.preset,
                           device=a.device, video_fps=a.video_fps)
    print(json.dumps(run_stroke_demo(cfg, a.out), indent=1))


if __name__ == "__main__":
    main()
