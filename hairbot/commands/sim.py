"""`hairbot sim`: simulate one comb stroke through a hairstyle; write strands, renders and the checks."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="simulate a comb stroke through a hairstyle", description=__doc__)
    p.add_argument("--preset", default="cpu-small", help="simulator preset: cpu-small | paper")
    p.add_argument("--style", default=None, help="hairstyle preset (default: the first training style)")
    p.add_argument("--steps", type=int, default=200, help="simulation steps (0.01 s each)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--no-stroke", action="store_true", help="no comb: let the hair rest")
    p.add_argument("--device", default="cpu", help="Warp device: cpu | cuda:0")
    p.add_argument("--strands", type=int, default=None, help="strand count (default from the preset)")
    p.add_argument("--vertices", type=int, default=None, help="vertices per strand (default from the preset)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hairbot.demos.sim_stroke import DemoConfig, run_demo

    cfg = DemoConfig(
        preset=args.preset, style=args.style, steps=args.steps, stroke=not args.no_stroke,
        device=args.device, strands=args.strands, vertices=args.vertices, seed=args.seed,
    )
    summary = run_demo(cfg, args.out)
    print(json.dumps({k: v for k, v in summary.items() if k != "tool_force_n"}, indent=1, default=_plain))
    return 0


def _plain(v):
    return v.item() if isinstance(v, np.generic) else str(v)
