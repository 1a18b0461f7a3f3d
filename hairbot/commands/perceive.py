"""`hairbot perceive`: estimate the hair state from rendered multi-view RGB-D of a simulated hairstyle and
score it against the simulator's strands.

Plans the capture poses through the arm (`--poses robot`: IK, safety, one trajectory) or on a sphere cap
(`--poses sphere`), renders each view, estimates the 2D orientation maps, lifts them to oriented 3D points
and voxelizes the state. Writes, in --out: views/<view>_rgb.png, _orientation.png, _confidence.png per view;
state.npz (the estimated HairState); errors.json (cd_point_mean_m, cd_point_p90_m, err_ori_mean_deg,
err_ori_p90_deg, views, wall_s: images to state, and the details), also printed to stdout; capture.json
(camera poses, the viewpoints the arm could not reach, the safety report).

With --from DIR it estimates the state of a capture folder instead (views.json + images, the layout of
`hairbot.perception.capture_files`; a real session's, or one written by --save-views) and writes
estimate.json (views used and skipped, timings) in place of errors.json: there is no ground truth.

    hairbot perceive --views 16 --out runs/perceive
    hairbot perceive --views 8 --style pixie --seed 3 --poses sphere --depth-noise --out runs/pixie
    hairbot perceive --views 8 --save-views runs/capture --out runs/a
    hairbot perceive --from runs/capture --out runs/b
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "perceive",
        help="estimate the hair state from rendered multi-view RGB-D of a simulated style",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--views", type=int, default=16, help="number of views (default 16; the paper: 56)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--style", default=None, help="hairstyle preset (default: the first unseen style)")
    p.add_argument("--seed", type=int, default=0, help="hairstyle seed")
    p.add_argument("--strands", type=int, default=None, help="strand count (default: the cpu-small preset's)")
    p.add_argument("--vertices", type=int, default=None, help="vertices per strand (default: cpu-small's)")
    p.add_argument("--steps", type=int, default=0, help="simulator steps to settle the hair first (default 0)")
    p.add_argument("--width", type=int, default=320, help="image width, px (default 320; the D405: 1280)")
    p.add_argument("--height", type=int, default=None, help="image height, px (default: width * 9 / 16)")
    p.add_argument("--poses", choices=("robot", "sphere"), default="robot", help="capture poses (default robot)")
    p.add_argument("--depth-noise", action="store_true", help="D405-like depth noise and holes")
    p.add_argument("--angles", type=int, default=180, help="Gabor filter angles (default 180, the published bank)")
    p.add_argument("--backend", choices=("opencv", "torch"), default="opencv", help="orientation filtering")
    p.add_argument("--device", default="cpu", help="torch device of --backend torch (cpu | cuda:0)")
    p.add_argument("--no-images", action="store_true", help="do not write the per-view PNGs")
    p.add_argument("--from", dest="source", type=Path, metavar="DIR", help="estimate from a capture folder")
    p.add_argument("--save-views", type=Path, metavar="DIR", help="also save the rendered views as a capture folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_count, check_output_dir

    check_count(args.views, "--views", 2)
    check_count(args.width, "--width", 16)
    check_count(args.height, "--height", 16)
    check_count(args.steps, "--steps", 0)
    check_count(args.angles, "--angles", 4)
    check_count(args.strands, "--strands", 1)
    check_count(args.vertices, "--vertices", 2)
    check_output_dir(args.out)

    from hairbot.hair.styles import UNSEEN_STYLES, style_config
    from hairbot.perception.cameras import Intrinsics
    from hairbot.perception.orientation import OrientationConfig
    from hairbot.perception.pipeline import PerceptionConfig, estimate_state
    from hairbot.perception.render import RenderConfig
    from hairbot.perception.simulate import capture_poses, render_views, simulated_hair, state_errors

    config = PerceptionConfig(
        orientation=OrientationConfig(num_angles=args.angles), backend=args.backend, device=args.device
    )
    t_start = time.perf_counter()
    if args.source is not None:
        from hairbot.perception.capture_files import load_views

        log(f"reading the capture in {args.source}")
        views, strands, poses, plan, report = load_views(args.source), None, None, None, {"source": str(args.source)}
    else:
        style = args.style or UNSEEN_STYLES[0]
        style_config(style)  # an unknown name raises ConfigError listing the valid ones
        check_output_dir(args.save_views, "--save-views")
        height = args.height or max(16, round(args.width * 9 / 16))
        log(f"hair: {style} seed {args.seed}" + (f", settling {args.steps} steps" if args.steps else ""))
        strands = simulated_hair(style, args.seed, args.strands, args.vertices, args.steps)
        log(f"capture poses: {args.views} from the {args.poses}")
        poses, plan = capture_poses(args.views, args.poses)
        intrinsics = Intrinsics.d405().scaled(args.width, height)
        log(f"rendering {len(poses)} views at {args.width} x {height}")
        render = RenderConfig(depth_noise=args.depth_noise, seed=args.seed)
        views = [r.view for r in render_views(strands, poses, intrinsics, render)]
        if args.save_views is not None:
            from hairbot.perception.capture_files import save_views

            save_views(views, args.save_views)
        report = {
            "style": style,
            "seed": args.seed,
            "strands": int(strands.shape[0]),
            "image_size": [args.width, height],
            "poses": args.poses,
            "depth_noise": bool(args.depth_noise),
        }
    log(f"estimating the state from {len(views)} views")
    result = estimate_state(views, config)
    errors = {}
    if strands is not None:
        log(f"scoring against the simulator's strands ({result.counts['kept']} points)")
        errors = state_errors(result.state, strands, result.points, seed=args.seed)

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    result.state.save(out / "state.npz")
    if not args.no_images:
        _write_images(out / "views", views, result)
    report = {
        **errors,
        "views": len(result.views),
        "wall_s": result.timings_s["total"],
        "views_requested": len(views) if args.source is not None else args.views,
        "views_skipped": result.skipped,
        **report,
        "backend": args.backend,
        "angles": args.angles,
        "points": result.counts,
        "timings_s": {**result.timings_s, "command": time.perf_counter() - t_start},
    }
    (out / ("errors.json" if strands is not None else "estimate.json")).write_text(json.dumps(report, indent=2) + "\n")
    if poses is not None:
        (out / "capture.json").write_text(json.dumps(_capture_json(poses, plan), indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def _write_images(folder: Path, views, result) -> None:
    from hairbot.files import save_png
    from hairbot.perception.orientation import confidence_to_gray, orientation_to_rgb

    folder.mkdir(parents=True, exist_ok=True)
    maps = dict(zip(result.views, result.orientations))
    for view in views:
        save_png(folder / f"{view.name}_rgb.png", view.rgb)
        if view.name in maps:
            save_png(folder / f"{view.name}_orientation.png", orientation_to_rgb(maps[view.name], view.mask))
            save_png(folder / f"{view.name}_confidence.png", confidence_to_gray(maps[view.name]))


def _capture_json(poses, plan) -> dict:
    data = {"T_head_cam": [p.round(6).tolist() for p in poses]}
    if plan is not None:
        data.update(
            q_rad=plan.q[: len(poses)].round(6).tolist(),
            skipped=plan.skipped,
            duration_s=None if plan.trajectory is None else float(plan.trajectory.duration_s),
            safety_passed=bool(plan.passed),
            safety=plan.report.to_json() if plan.report is not None else [],
        )
    return data


def log(message: str) -> None:
    print(f"perceive: {message}", file=sys.stderr, flush=True)
