"""Time the state pipeline's hot paths: voxelization, motion maps, segment tracing and CD_strand.

    python tools/bench_metrics.py                       # CPU, paper sizes (50K points, 48 motions / states)
    python tools/bench_metrics.py --device cuda --json out/bench_metrics.json
    python tools/bench_metrics.py --batch 4 --strands 200 --repeats 2   # a quick run

Each case runs `--warmup` times, then `--repeats` times; the table gives the median and the minimum, in ms
(CUDA timings synchronise before reading the clock).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from hairbot.hair.styles import make_hairstyle
from hairbot.metrics import cd_strand_batched
from hairbot.state import (
    VOXEL_POINTS,
    GridConfig,
    MotionConfig,
    SegmentConfig,
    downsample_points,
    motion_map_from_poses,
    strands_to_points,
    trace_segments,
    voxelize_points,
    voxelize_points_torch,
)


def timed(fn: Callable[[], object], device: torch.device, warmup: int, repeats: int) -> list[float]:
    """Wall times of `repeats` calls after `warmup` calls, ms."""

    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    for _ in range(warmup):
        fn()
    sync()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        sync()
        times.append((time.perf_counter() - start) * 1e3)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")
    parser.add_argument("--batch", type=int, default=48, help="motions / predicted states per batch (paper: 48)")
    parser.add_argument("--strands", type=int, default=2000, help="strands of the test hairstyle (paper: 2K)")
    parser.add_argument("--points", type=int, default=VOXEL_POINTS, help="points voxelized per state (paper: 50K)")
    parser.add_argument("--seeds", type=int, default=SegmentConfig().num_seeds, help="segments per state")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    device = torch.device(args.device)
    grid = GridConfig()
    motion = MotionConfig()
    segments = SegmentConfig(num_seeds=args.seeds)

    strands = make_hairstyle("long_straight_middle", num_strands=args.strands, num_vertices=100, seed=0).positions
    dense_xyz, dense_dir = strands_to_points(strands)
    clouds = [downsample_points(dense_xyz, dense_dir, args.points, seed=s) for s in range(args.batch)]
    xyz_np, dir_np = clouds[0]
    xyz = torch.tensor(np.stack([c[0] for c in clouds]), device=device)  # [B, P, 3]
    dirs = torch.tensor(np.stack([c[1] for c in clouds]), device=device)
    states = voxelize_points_torch(xyz, dirs, grid)  # [B, X, Y, Z]
    goal_segments = trace_segments(states[0], segments)
    pred_segments = trace_segments(states, segments)
    rng = np.random.default_rng(0)
    tips = torch.tensor(
        rng.uniform(-0.08, 0.08, size=(args.batch, motion.num_poses, 3)), dtype=torch.float32, device=device
    )
    axes = torch.tensor(rng.normal(size=(args.batch, motion.num_poses, 3)), dtype=torch.float32, device=device)

    cases: list[tuple[str, str, Callable[[], object]]] = [
        ("voxelize numpy", f"1 x {len(xyz_np)} points, float64, CPU", lambda: voxelize_points(xyz_np, dir_np, grid)),
        ("voxelize torch", f"1 x {xyz.shape[1]} points", lambda: voxelize_points_torch(xyz[0], dirs[0], grid)),
        (
            "voxelize torch batched",
            f"{args.batch} x {xyz.shape[1]} points",
            lambda: voxelize_points_torch(xyz, dirs, grid),
        ),
        (
            "motion maps",
            f"{args.batch} motions x K={motion.num_poses} -> [B, 64, 64, 128, K, 2] float32",
            lambda: motion_map_from_poses(tips, axes, grid, motion),
        ),
        (
            "trace segments",
            f"{args.batch} states x {segments.num_seeds} seeds x {segments.num_vertices} vertices",
            lambda: trace_segments(states, segments),
        ),
        (
            "cd_strand batched",
            f"{args.batch} states vs goal, {segments.num_seeds} segments each",
            lambda: cd_strand_batched(pred_segments, goal_segments),
        ),
        (
            "trace + cd_strand",
            "the planner's cost from predicted grids",
            lambda: cd_strand_batched(trace_segments(states, segments), goal_segments),
        ),
    ]
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor() or "cpu"
    print(f"device {device} ({name}), torch {torch.__version__}, {torch.get_num_threads()} CPU threads")
    print(f"{'case':26s} {'median ms':>10s} {'min ms':>9s}  detail")
    results = []
    for label, detail, fn in cases:
        times = timed(fn, device, args.warmup, args.repeats)
        median, best = statistics.median(times), min(times)
        print(f"{label:26s} {median:10.2f} {best:9.2f}  {detail}")
        results.append({"case": label, "median_ms": median, "min_ms": best, "repeats": args.repeats, "detail": detail})
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "device": str(device),
                    "device_name": name,
                    "torch": torch.__version__,
                    "cpu_threads": torch.get_num_threads(),
                    "batch": args.batch,
                    "strands": args.strands,
                    "points": args.points,
                    "results": results,
                },
                indent=1,
            )
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
