"""`hairbot demo`: one closed-loop hair styling episode in simulation, on the CPU defaults.

A hairstyle is messed by random strokes against its flow (the case), then the arm combs it back toward its
neat state: at every step the scene's strands are voxelized (oracle), MPPI plans a stroke with the dynamics
model toward the goal, and the robot-checked trajectory runs in the coupled MuJoCo + Warp scene, until the
relative error CD_strand(current, goal) / CD_strand(initial, goal) falls below the case's threshold or the
steps run out. The dynamics model is the strand simulator (exact, slow) until the learned cpu-small model
ships; `--dynamics identity` plans with no model (the floor). About 5 minutes on two cores at most.

Writes episode.json (relative_error, success, threshold, strokes, plan_wall_s, the settings that ran),
episode.png (goal, initial, every step, final) and error.png (the error curve); prints a JSON summary.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

CASES = ("easy", "medium", "hard")
DYNAMICS = ("simulator", "identity", "learned")
GRAVITY = ("always", "off")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="closed-loop hair styling: mess a hairstyle, comb it back with MPPI",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--style", default="bob_fringe", help="hairstyle preset (hairbot styles --list)")
    p.add_argument(
        "--case",
        default="medium",
        help="how messy the start is: easy (1 stroke, success below 0.90) | medium (2 strokes, 0.70; the "
        "default) | hard (4 strokes, 0.70)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the messing strokes and the MPPI noise")
    p.add_argument("--device", default="cpu", help="Warp device: cpu | cuda:0")
    p.add_argument(
        "--planner",
        default="mppi",
        help="mppi (the model-based planner; the default) | rule_based (the paper's baseline: orientation "
        "differences, no model)",
    )
    p.add_argument(
        "--perception",
        default="oracle",
        help="what the planner sees: oracle (the strands voxelized; the default) | estimated (rendered "
        "wrist-camera views -> orientation maps -> state, `hairbot perceive`'s pipeline)",
    )
    p.add_argument("--views", type=int, default=8, help="views of --perception estimated (default 8)")
    p.add_argument(
        "--guided",
        type=int,
        default=0,
        help="MPPI samples per step seeded by the rule-based planner's candidates (default 0: plain MPPI)",
    )
    p.add_argument(
        "--dynamics",
        default="simulator",
        help="the planner's model: simulator (the strand solver; the default) | identity (no model) | learned "
        "(the --model weights)",
    )
    p.add_argument(
        "--model",
        default="cpu-small",
        help="with --dynamics learned: a shipped model name (cpu-small) or a weights / hairbot train run folder",
    )
    p.add_argument(
        "--preset",
        default="cpu-small",
        help="the hair's simulator preset (the scene and the simulator model): cpu-small (the default) | "
        "physical (Cosserat strands with SI materials, docs/physical.md) | paper",
    )
    p.add_argument(
        "--gravity",
        default=None,
        help="the hair's gravity: always (the paper's; the hairstyle is settled under it first and the settled "
        "hair is the goal) | off (combed hair stays put)",
    )
    p.add_argument("--steps", type=int, default=6, help="planning steps at most (default 6; the paper's budget: 15)")
    p.add_argument("--strands", type=int, default=100, help="strand count (default 100)")
    p.add_argument("--vertices", type=int, default=16, help="vertices per strand (default 16)")
    p.add_argument("--samples", type=int, default=12, help="MPPI samples per step (default 12; the paper's: 48)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_count, check_device, check_output_dir
    from hairbot.errors import ConfigError

    if args.case not in CASES:
        raise ConfigError(f"--case {args.case!r}: expected one of {', '.join(CASES)}")
    if args.perception not in ("oracle", "estimated"):
        raise ConfigError(f"--perception {args.perception!r}: expected oracle or estimated")
    check_count(args.views, "--views", 2)
    if args.planner not in ("mppi", "rule_based"):
        raise ConfigError(f"--planner {args.planner!r}: expected mppi or rule_based")
    if args.dynamics not in DYNAMICS:
        raise ConfigError(f"--dynamics {args.dynamics!r}: expected one of {', '.join(DYNAMICS)}")
    if args.gravity not in (None, *GRAVITY):
        raise ConfigError(f"--gravity {args.gravity!r}: expected one of {', '.join(GRAVITY)}")
    from hairbot.sim.config import PRESETS

    if args.preset not in PRESETS:
        raise ConfigError(f"--preset {args.preset!r}: expected one of {', '.join(PRESETS)}")
    check_count(args.steps, "--steps", 1)
    check_count(args.strands, "--strands", 1)
    check_count(args.vertices, "--vertices", 2)
    check_count(args.samples, "--samples", 1)
    check_count(args.guided, "--guided", 0)
    check_output_dir(args.out)
    from hairbot.hair.styles import STYLE_NAMES

    if args.style not in STYLE_NAMES:
        raise ConfigError(f"--style {args.style!r}: unknown hairstyle; valid: {', '.join(STYLE_NAMES)}")
    from dataclasses import replace

    from hairbot.demos.closed_loop import DEMO_MPPI, ClosedLoopDemoConfig, run_closed_loop_demo

    cfg = ClosedLoopDemoConfig(
        style=args.style,
        case=args.case,
        seed=args.seed,
        device=args.device,
        method=args.planner,
        guided=args.guided,
        perception=args.perception,
        views=args.views,
        dynamics=args.dynamics,
        model=args.model,
        preset=args.preset,
        steps=args.steps,
        strands=args.strands,
        vertices=args.vertices,
        mppi=replace(DEMO_MPPI, num_samples=args.samples),
        **({} if args.gravity is None else {"gravity": args.gravity}),
        progress=not args.no_progress,
    )
    cfg.validate()
    check_device(args.device)
    summary = run_closed_loop_demo(cfg, args.out)
    print(json.dumps(summary, indent=1))
    return 0
