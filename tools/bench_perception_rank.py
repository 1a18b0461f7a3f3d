"""The planner's cost on the estimated state against the oracle state: rank agreement (Spearman, Kendall) of one
MPPI iteration's samples, per style and view count (issue 27, section 3; `hairbot.planning.ranking`).

    python tools/bench_perception_rank.py --views 16,8 --json out/bench_perception_rank.json        # CPU
    python tools/bench_perception_rank.py --views 56,32,16,8 --styles pixie,curly_bob --json out/r.json
    python tools/bench_perception_rank.py --views 3 --styles pixie --width 64 --strands 40 --vertices 8 \\
        --samples 4 --poses sphere                                                                    # a smoke run

Per style: the goal is the style's procedural strands (cpu-small size by default) voxelized on the model's
grid; the current hair is the same strands bent by a smooth random displacement field
(`hairbot.data.pretraining.deform_strands`, `--seed`). The oracle state is the current strands voxelized; the
estimated state comes from `--views` rendered wrist-camera views of them (`hairbot.perception`, 320 x 180, the
arm's capture poses). One MPPI iteration's `--samples` samples (48, horizon 2, the planner's noise from its
initial mean) are rolled out by the dynamics model (`--dynamics learned --model cpu-small`, the shipped model;
the identity model's costs all tie, so it has no ranking) from both states and scored by the planner's
objective against the goal; the table gives Spearman's rho, Kendall's tau-b, whether the best sample is the
same, the regret (oracle cost of the estimate's best less the oracle best) and the estimate's perception error
(CD_point mean). The "floor" row of each style (views 0) scores a second oracle state, the same strands moved
`--floor-shift-mm` (2 mm, a fifth of a cpu-small voxel) sideways: how much of the order survives a small change
of the input that no camera causes (its CD_point to the strands is about the estimates'; `--floor-shift-mm 0`
skips it). --json writes every case, the
means per view count and the machine.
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


def machine_info() -> dict:
    """The keys of tools/bench_perception.py's "machine", plus the load (the cores are shared)."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--views", default="16,8", help="comma-separated view counts (default 16,8)")
    parser.add_argument("--styles", default="unseen", help="comma-separated styles, or 'unseen' (default)")
    parser.add_argument("--dynamics", choices=("learned", "identity"), default="learned")
    parser.add_argument("--model", default="cpu-small", help="learned weights: a shipped name or a folder")
    parser.add_argument("--device", default="cpu", help="torch device of the model and the cost")
    parser.add_argument("--samples", type=int, default=48, help="MPPI samples (the paper's 48)")
    parser.add_argument("--horizon", type=int, default=2, help="strokes per sequence (the paper's 2)")
    parser.add_argument("--seed", type=int, default=0, help="hairstyle, deformation, render and MPPI seed")
    parser.add_argument("--strands", type=int, default=None, help="strands (default: cpu-small, 200)")
    parser.add_argument("--vertices", type=int, default=None, help="vertices per strand (default: cpu-small, 32)")
    parser.add_argument("--width", type=int, default=320, help="image width px (height 9/16 of it)")
    parser.add_argument("--poses", choices=("robot", "sphere"), default="robot")
    parser.add_argument("--floor-shift-mm", type=float, default=2.0, help="the floor row's shift (0: no floor row)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()

    from hairbot import Planner, PlannerConfig
    from hairbot.data.pretraining import deform_strands
    from hairbot.dynamics import IdentityDynamics
    from hairbot.dynamics.config import DynamicsModelConfig
    from hairbot.perception.cameras import Intrinsics
    from hairbot.perception.pipeline import PerceptionConfig, estimate_state
    from hairbot.perception.simulate import capture_poses, render_views, simulated_hair, state_errors
    from hairbot.planning import MPPIConfig
    from hairbot.planning.ranking import first_samples, rank_agreement, sample_costs
    from hairbot.state.voxelize import voxelize_strands

    counts = [int(v) for v in args.views.split(",") if v.strip()]
    if not counts or min(counts) < 2:
        parser.error(f"--views: expected view counts >= 2, got {args.views!r}")
    if args.samples < 3 or args.horizon < 1:
        parser.error(f"--samples >= 3 and --horizon >= 1 expected, got {args.samples} and {args.horizon}")
    styles = list(UNSEEN_STYLES) if args.styles == "unseen" else [s.strip() for s in args.styles.split(",")]
    for style in styles:
        style_config(style)
    device = torch.device(args.device)
    if args.dynamics == "learned":
        from hairbot.dynamics.learned import LearnedDynamics

        model = LearnedDynamics.load(args.model, device=device)
    else:
        model = IdentityDynamics(grid=DynamicsModelConfig.preset("cpu-small").grid)
    grid = model.grid
    height = max(16, round(args.width * 9 / 16))
    intrinsics = Intrinsics.d405().scaled(args.width, height)
    perception = PerceptionConfig(grid=grid, device=args.device)
    config = PlannerConfig(mppi=MPPIConfig(num_samples=args.samples, horizon=args.horizon, seed=args.seed))

    poses = {}
    for n in counts:
        start = time.perf_counter()
        poses[n], _ = capture_poses(n, args.poses)
        print(f"poses: {len(poses[n])} of {n} from the {args.poses} in {time.perf_counter() - start:.1f} s",
              file=sys.stderr)  # fmt: skip

    cases = []
    print(
        f"{'style':<18} {'views':>5} {'spearman':>8} {'kendall':>8} {'top1':>5} {'regret':>9} {'CD mean':>9} {'s':>6}"
    )
    for style in styles:
        neat = simulated_hair(style, args.seed, args.strands, args.vertices)
        current = deform_strands(neat, np.random.default_rng(args.seed), amplitude_m=0.02, bumps=4)
        goal = voxelize_strands(neat, grid, seed=0)
        oracle = voxelize_strands(current, grid, seed=0)
        planner = Planner(model, goal, config)
        samples = first_samples(planner)
        start = time.perf_counter()
        oracle_costs = sample_costs(planner, oracle, *samples)
        oracle_s = time.perf_counter() - start
        for n in ([0] if args.floor_shift_mm > 0 else []) + counts:
            start = time.perf_counter()
            if n == 0:  # the floor: the same strands moved sideways (+x) by a fraction of a voxel
                shifted = current + np.array([args.floor_shift_mm * 1e-3, 0.0, 0.0], dtype=current.dtype)
                state, names = voxelize_strands(shifted, grid, seed=0), []
            else:
                views = [r.view for r in render_views(current, poses[n], intrinsics)]
                result = estimate_state(views, perception)
                state, names = result.state, result.views
            estimate_s = time.perf_counter() - start
            start = time.perf_counter()
            estimated_costs = sample_costs(planner, state, *samples)
            agreement = rank_agreement(oracle_costs, estimated_costs)
            errors = state_errors(state, current, seed=args.seed)
            finite = np.isfinite(oracle_costs) & np.isfinite(estimated_costs)
            case = {
                "style": style,
                "views_requested": n,
                "views": len(names),
                **agreement.to_json(),
                "oracle_cost_m": {
                    "min": float(oracle_costs[finite].min()),
                    "max": float(oracle_costs[finite].max()),
                },
                "estimated_cost_m": {
                    "min": float(estimated_costs[finite].min()),
                    "max": float(estimated_costs[finite].max()),
                },
                "cd_point_mean_m": errors["cd_point_mean_m"],
                "err_ori_mean_deg": errors["err_ori_mean_deg"],
                "oracle_costs_m": [float(c) if np.isfinite(c) else None for c in oracle_costs],
                "estimated_costs_m": [float(c) if np.isfinite(c) else None for c in estimated_costs],
                "wall_s": {"oracle_costs": oracle_s, "estimate": estimate_s, "costs": time.perf_counter() - start},
            }
            cases.append(case)
            fmt = lambda x: "nan" if x is None else f"{x:.3f}"  # noqa: E731
            print(
                f"{style:<18} {case['views'] or 'floor':>5} {fmt(case['spearman']):>8} {fmt(case['kendall']):>8} "
                f"{str(case['top1']):>5} {(case['regret_m'] or 0) * 1e3:>7.3f}mm "
                f"{case['cd_point_mean_m'] * 1e3:>7.2f}mm {sum(case['wall_s'].values()):>6.1f}",
                flush=True,
            )
    means = {}
    for n in ([0] if args.floor_shift_mm > 0 else []) + counts:
        rows = [c for c in cases if c["views_requested"] == n]
        means[str(n)] = {
            k: float(np.nanmean([np.nan if c[k] is None else float(c[k]) for c in rows]))
            for k in ("spearman", "kendall", "top1", "regret_m", "cd_point_mean_m")
        }
        m = means[str(n)]
        print(
            f"{'mean':<18} {n or 'floor':>5} {m['spearman']:>8.3f} {m['kendall']:>8.3f} {m['top1']:>5.2f} "
            f"{m['regret_m'] * 1e3:>7.3f}mm {m['cd_point_mean_m'] * 1e3:>7.2f}mm"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        report = {
            "settings": {
                "styles": styles,
                "views": counts,
                "dynamics": args.dynamics,
                "model": args.model if args.dynamics == "learned" else None,
                "grid": {"shape": list(grid.shape), "voxel_m": grid.voxel_m},
                "samples": args.samples,
                "horizon": args.horizon,
                "image_size": [args.width, height],
                "poses": args.poses,
                "device": args.device,
                "seed": args.seed,
                "floor_shift_mm": args.floor_shift_mm,
            },
            "machine": machine_info(),
            "means": means,
            "cases": cases,
        }
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
