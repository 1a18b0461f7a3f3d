"""Accuracy and speed of hair state estimation on rendered views of simulated hair, against the simulator's
strands, for several view counts and styles (default: the 7 unseen styles, 56 / 32 / 16 / 8 views).

    python tools/bench_perception.py                                   # cpu-small hair, 320 x 180 views
    python tools/bench_perception.py --views 16 --styles pixie --json out/bench_perception.json
    python tools/bench_perception.py --strands 2000 --vertices 100 --width 1280 --backend torch --device cuda
    python tools/bench_perception.py --views 3 --styles pixie --width 64 --strands 40 --vertices 8  # a smoke run

Per case: CD_point and Err_ori (mean, 90th percentile) of the estimated state against the true one (paper
protocol, `hairbot.perception.simulate.state_errors`), and the time from images to state (checks,
orientation maps, lifting, voxelization). The capture poses come from the arm (`--poses robot`, planned once
per view count) or the sphere cap. Rendering and scoring are not timed. The table goes to stdout, --json
writes every case, the per-view-count means over the styles and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hairbot.hair.styles import UNSEEN_STYLES, style_config
from hairbot.perception.cameras import Intrinsics
from hairbot.perception.orientation import OrientationConfig
from hairbot.perception.pipeline import PerceptionConfig, estimate_state
from hairbot.perception.render import RenderConfig
from hairbot.perception.simulate import capture_poses, render_views, simulated_hair, state_errors

METRICS = ("cd_point_mean_m", "cd_point_p90_m", "err_ori_mean_deg", "err_ori_p90_deg", "wall_s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--views", default="56,32,16,8", help="comma-separated view counts (default 56,32,16,8)")
    parser.add_argument("--styles", default="unseen", help="comma-separated styles, or 'unseen' (default)")
    parser.add_argument("--seed", type=int, default=0, help="hairstyle and render seed")
    parser.add_argument("--strands", type=int, default=None, help="strands (default: cpu-small, 200)")
    parser.add_argument("--vertices", type=int, default=None, help="vertices per strand (default: cpu-small, 32)")
    parser.add_argument("--width", type=int, default=320, help="image width px (height 9/16 of it; D405: 1280)")
    parser.add_argument("--poses", choices=("robot", "sphere"), default="robot")
    parser.add_argument("--depth-noise", action="store_true", help="D405-like depth noise and holes")
    parser.add_argument("--angles", type=int, default=180, help="Gabor filter angles (default 180)")
    parser.add_argument("--backend", choices=("opencv", "torch"), default="opencv")
    parser.add_argument("--device", default="cpu", help="torch device of --backend torch")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()

    counts = [int(v) for v in args.views.split(",") if v.strip()]
    if not counts or min(counts) < 2:
        parser.error(f"--views: expected view counts >= 2, got {args.views!r}")
    styles = list(UNSEEN_STYLES) if args.styles == "unseen" else [s.strip() for s in args.styles.split(",")]
    for style in styles:
        style_config(style)
    height = max(16, round(args.width * 9 / 16))
    intrinsics = Intrinsics.d405().scaled(args.width, height)
    config = PerceptionConfig(
        orientation=OrientationConfig(num_angles=args.angles), backend=args.backend, device=args.device
    )
    render = RenderConfig(depth_noise=args.depth_noise, seed=args.seed)

    poses = {}
    for n in counts:
        start = time.perf_counter()
        poses[n], _ = capture_poses(n, args.poses)
        print(f"poses: {len(poses[n])} of {n} from the {args.poses} in {time.perf_counter() - start:.1f} s",
              file=sys.stderr)  # fmt: skip
    hair = {style: simulated_hair(style, args.seed, args.strands, args.vertices) for style in styles}
    if args.backend == "torch":  # warm up the device (kernels, allocator) outside the timings
        estimate_state([r.view for r in render_views(hair[styles[0]], poses[counts[0]][:2], intrinsics, render)],
                       config)  # fmt: skip

    cases = []
    print(f"{'style':<18} {'views':>5} {'CD mean':>9} {'CD p90':>9} {'ori mean':>9} {'ori p90':>9} {'s':>7}")
    for style in styles:
        for n in counts:
            views = [r.view for r in render_views(hair[style], poses[n], intrinsics, render)]
            result = estimate_state(views, config)
            errors = state_errors(result.state, hair[style], result.points, seed=args.seed)
            case = {
                "style": style,
                "views_requested": n,
                "views": len(result.views),
                **errors,
                "wall_s": result.timings_s["total"],
                "timings_s": result.timings_s,
                "points": result.counts,
                "skipped": result.skipped,
            }
            cases.append(case)
            print(
                f"{style:<18} {case['views']:>5} {case['cd_point_mean_m'] * 1e3:>7.2f}mm "
                f"{case['cd_point_p90_m'] * 1e3:>7.2f}mm {case['err_ori_mean_deg']:>8.1f}° "
                f"{case['err_ori_p90_deg']:>8.1f}° {case['wall_s']:>7.2f}",
                flush=True,
            )
    means = {}
    for n in counts:
        rows = [c for c in cases if c["views_requested"] == n]
        means[str(n)] = {k: float(np.mean([c[k] for c in rows])) for k in METRICS}
        m = means[str(n)]
        print(
            f"{'mean':<18} {n:>5} {m['cd_point_mean_m'] * 1e3:>7.2f}mm {m['cd_point_p90_m'] * 1e3:>7.2f}mm "
            f"{m['err_ori_mean_deg']:>8.1f}° {m['err_ori_p90_deg']:>8.1f}° {m['wall_s']:>7.2f}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        result = {
            "settings": {
                "styles": styles,
                "views": counts,
                "image_size": [args.width, height],
                "strands": int(next(iter(hair.values())).shape[0]),
                "vertices": int(next(iter(hair.values())).shape[1]),
                "poses": args.poses,
                "depth_noise": args.depth_noise,
                "backend": args.backend,
                "angles": args.angles,
                "device": args.device,
                "seed": args.seed,
            },
            "machine": {
                "platform": platform.platform(),
                "processor": platform.processor() or platform.machine(),
                "cpu_count": os.cpu_count(),
                "torch_threads": torch.get_num_threads(),
                "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
            },
            "means": means,
            "cases": cases,
        }
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
