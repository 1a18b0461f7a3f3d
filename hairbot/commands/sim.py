"""`hairbot sim`: simulate one comb stroke through a hairstyle; write strands, renders and the checks.

By default it runs the whole stroke and then lets the hair settle (`--steps` counts the steps instead), and
writes initial.npz / final.npz (strands), stroke.json, summary.json (the physics checks, also printed to
stdout as JSON), initial.png / final.png and compare.png (before and after, labelled, with the comb's path).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim",
        help="simulate a comb stroke through a hairstyle",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--preset", default="cpu-small", help="simulator preset: cpu-small | paper | physical")
    p.add_argument("--style", default=None, help="hairstyle preset (default: the first training style)")
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="simulation steps, 0.01 s each (default: the stroke's duration plus a settle time, "
        "the hair coming to rest)",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--no-stroke", action="store_true", help="no comb: let the hair rest")
    p.add_argument("--device", default="cpu", help="Warp device: cpu | cuda:0")
    p.add_argument("--strands", type=int, default=None, help="strand count (default from the preset)")
    p.add_argument("--vertices", type=int, default=None, help="vertices per strand (default from the preset)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_count, check_device, check_output_dir

    check_count(args.steps, "--steps", 1)
    check_count(args.strands, "--strands", 1)
    check_count(args.vertices, "--vertices", 2)
    check_output_dir(args.out)
    from hairbot.demos.sim_stroke import DemoConfig, run_demo

    cfg = DemoConfig(
        preset=args.preset,
        style=args.style,
        steps=args.steps,
        stroke=not args.no_stroke,
        device=args.device,
        strands=args.strands,
        vertices=args.vertices,
        seed=args.seed,
        progress=not args.no_progress,
    )
    cfg.validate()
    check_device(args.device)
    summary = run_demo(cfg, args.out)
    print(json.dumps({k: v for k, v in summary.items() if k != "tool_force_n"}, indent=1, default=_plain))
    return 0


def _plain(v):
    import numpy as np

    return v.item() if isinstance(v, np.generic) else str(v)
