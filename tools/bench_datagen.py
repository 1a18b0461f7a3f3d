"""Benchmark dataset generation: transitions per hour, per stage, and the projected cost of the paper's set.

    python tools/bench_datagen.py --device cpu --preset cpu-small
    python tools/bench_datagen.py --device cuda:0 --preset paper --worlds 32 --json out/bench_datagen.json
    python tools/bench_datagen.py --device cuda:0 --preset paper --sim '{"gravity_threshold": 0.02}'
    python tools/bench_datagen.py --device cpu --preset cpu-small --strands 60 --vertices 16 --worlds 2 \
        --motions 2 --kinematic-only            # tiny smoke run

Runs `hairbot.data.generate_dataset` on the given styles (default: one) into a temporary folder, or into
`--out DIR` to keep the dataset (after a one-stroke warm-up run that loads the kernels), then reads the
shards back for the simulated world-steps. Reports candidate and kept
transitions per hour, seconds per stage (stroke sampling with the robot checks, simulation, the recorded
states' checks, voxelization, writing), world-steps per second of the "simulate" stage, and the hours the
paper's 10K kept training transitions would take at that rate. On a GPU the recorded states are checked and
voxelized by a thread while the solver steps on, so "simulate" is the whole simulation's wall time and the
"record" and "voxelize" seconds overlap it. "kept" depends on the filters and, at small
strand counts, mostly on how often a sparse head of hair is missed by the comb (no_contact).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import warp as wp

from hairbot.commands.args import sim_overrides
from hairbot.commands.data import parse_styles
from hairbot.data import Shard, generate_dataset, preset_config
from hairbot.data.store import complete_shards
from hairbot.data.units import last_recorded_steps
from hairbot.errors import ConfigError
from hairbot.hair.styles import TRAIN_STYLES

PAPER_TRANSITIONS = 10_000
"""Kept training transitions of the paper's dataset (Experiments > "Data")."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="cpu | cuda:0")
    parser.add_argument("--preset", default="cpu-small", help="cpu-small | paper")
    parser.add_argument("--styles", default=TRAIN_STYLES[0], help="comma-separated styles or a split name")
    parser.add_argument("--worlds", type=int, default=None, help="worlds per unit (default: the preset's)")
    parser.add_argument("--strokes-per-world", type=int, default=None)
    parser.add_argument("--motions", type=int, default=None, help="strokes per style (default: one full unit)")
    parser.add_argument("--strands", type=int, default=None)
    parser.add_argument("--vertices", type=int, default=None)
    parser.add_argument("--kinematic-only", action="store_true", help="drive the hair with the sampled strokes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument("--out", type=Path, default=None, help="keep the dataset in this new folder")
    parser.add_argument(
        "--sim",
        type=sim_overrides,
        default=None,
        help="SimConfig overrides (a JSON object), e.g. '{\"gravity_threshold\": 0.02}'",
    )
    parser.add_argument(
        "--progress",
        action="store_true",
        help="show the generator's progress bar (a run cut short then still says how far it got)",
    )
    args = parser.parse_args()
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out} exists: a resumed dataset would time only its missing shards")
    styles = parse_styles(args.styles)
    wp.config.log_level = wp.LOG_WARNING

    overrides = {
        k: v
        for k, v in (
            ("worlds", args.worlds),
            ("strokes_per_world", args.strokes_per_world),
            ("strands", args.strands),
            ("vertices", args.vertices),
        )
        if v is not None
    }
    if args.kinematic_only:
        overrides["tool_path"] = "stroke"
    if args.sim is not None:
        overrides["sim"] = args.sim
    try:
        probe = preset_config(args.preset, styles=styles, motions=1, seed=args.seed, **overrides)
    except ConfigError as exc:
        parser.error(str(exc))
    motions = args.motions or probe.motions_per_unit
    config = preset_config(args.preset, styles=styles, motions=motions, seed=args.seed, **overrides)

    with tempfile.TemporaryDirectory() as tmp:
        warm = preset_config(
            args.preset,
            styles=styles[:1],
            motions=1,
            seed=args.seed + 1,
            **{**overrides, "worlds": 1, "strokes_per_world": 1},
        )
        generate_dataset(warm, Path(tmp) / "warmup", device=args.device, progress=False)
        start = time.perf_counter()
        root = args.out or Path(tmp) / "bench"
        summary = generate_dataset(config, root, device=args.device, progress=args.progress)
        wall = time.perf_counter() - start
        world_steps = 0  # simulated: a world pauses after its last recorded state
        for path in complete_shards(root).values():
            shard = Shard(path)
            worlds = shard.read("tool/active").shape[0]
            world_steps += int(last_recorded_steps(shard.read("states/world"), shard.read("states/step"), worlds).sum())

    stages = summary["stage_s"]
    kept, candidates = summary["transitions"], summary["candidates"]
    result = {
        "machine": platform.processor() or platform.machine(),
        "device": args.device,
        "preset": args.preset,
        "styles": list(styles),
        "strands": config.strands,
        "vertices": config.vertices,
        "worlds": config.worlds,
        "strokes": motions,
        "tool_path": config.tool_path,
        "sim": config.to_dict()["sim"],
        "wall_s": wall,
        "candidates": candidates,
        "transitions": kept,
        "candidates_per_hour": 3600.0 * candidates / wall,
        "transitions_per_hour": 3600.0 * kept / wall,
        "world_steps": world_steps,
        "world_steps_per_s": world_steps / stages["simulate"] if stages.get("simulate") else float("nan"),
        "stage_s": stages,
        "filtered": summary["dataset"]["totals"]["filtered"],
        "rejected_strokes": summary["dataset"]["totals"]["rejected_strokes"],
        "paper_10k_hours": PAPER_TRANSITIONS / (3600.0 * kept / wall) if kept else float("inf"),
        "command": f"python tools/bench_datagen.py --device {args.device} --preset {args.preset} --styles {args.styles}"
        + "".join(f" --{k.replace('_', '-')} {v}" for k, v in overrides.items() if k not in ("tool_path", "sim"))
        + (f" --sim '{json.dumps(args.sim)}'" if args.sim is not None else "")
        + (f" --motions {args.motions}" if args.motions else "")
        + (" --kinematic-only" if args.kinematic_only else ""),
    }
    print(
        f"{args.preset} on {args.device}: {config.strands} strands x {config.vertices} vertices, "
        f"{config.worlds} worlds, {motions} strokes of each of {', '.join(styles)} ({config.tool_path} tool path)"
    )
    print(
        f"  {candidates} candidates, {kept} kept in {wall:.1f} s: {result['candidates_per_hour']:.0f} candidates/h, "
        f"{result['transitions_per_hour']:.0f} kept transitions/h"
    )
    print(f"  solver: {world_steps} world-steps, {result['world_steps_per_s']:.1f} world-steps/s")
    print("  stages: " + ", ".join(f"{k} {v:.1f} s ({100 * v / wall:.0f} %)" for k, v in stages.items()))
    print(f"  filtered {result['filtered']}; rejected strokes {result['rejected_strokes']}")
    print(f"  paper's 10K kept transitions at this rate: {result['paper_10k_hours']:.1f} h")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1, default=str))


if __name__ == "__main__":
    main()
