"""`hairbot styles`: list the hairstyle presets, or draw a contact sheet of them (front + side view each)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("styles", help="list the hairstyle presets or draw a contact sheet", description=__doc__)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--list", action="store_true", help="print every preset with its split and key parameters")
    what.add_argument("--out", type=Path, help="folder for styles.png, the contact sheet of the presets")
    p.add_argument("--strands", type=int, default=600, help="strands per style (default 600)")
    p.add_argument(
        "--vertices", type=int, default=100, help="vertices per strand (default 100; fewer turn curls into waves)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", nargs="+", metavar="STYLE", help="only these presets (names as --list prints them)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_count, check_output_dir
    from hairbot.errors import ConfigError
    from hairbot.hair.styles import STYLE_NAMES, style_config, style_description, style_split

    unknown = [name for name in args.only or () if name not in STYLE_NAMES]
    if unknown:
        raise ConfigError(f"--only: unknown hairstyle {unknown[0]!r}; valid names: {', '.join(STYLE_NAMES)}")
    check_count(args.strands, "--strands", 1)
    check_count(args.vertices, "--vertices", 2)
    check_output_dir(args.out)
    names = list(args.only or STYLE_NAMES)
    for name in names:  # every size problem (e.g. curls too fine for --vertices) before any drawing
        style_config(name, num_strands=args.strands, num_vertices=args.vertices, seed=args.seed)
    if args.list:
        for name in names:
            cfg = style_config(name, num_strands=args.strands, num_vertices=args.vertices, seed=args.seed)
            print(f"{name:22s} {style_split(name):7s} {style_description(name)}")
            print(f"{'':30s} {cfg.summary()}")
        return 0
    return _contact_sheet(args, names)


def _contact_sheet(args: argparse.Namespace, names: list[str]) -> int:
    from tqdm import tqdm

    from hairbot.hair.render import render_views, save_png, tile
    from hairbot.hair.styles import make_hairstyle, style_split

    t0 = time.perf_counter()
    panels = []
    for name in tqdm(names, desc="styles", unit="style", file=sys.stderr):
        hair = make_hairstyle(name, num_strands=args.strands, num_vertices=args.vertices, seed=args.seed)
        panels.append(
            render_views(hair, views=("front", "side"), size=(220, 280), title=f"{name} ({style_split(name)})")
        )
    path = args.out / "styles.png"
    save_png(path, tile(panels, columns=3))
    print(
        f"{len(names)} styles, {args.strands} strands x {args.vertices} vertices, "
        f"{time.perf_counter() - t0:.1f} s -> {path}"
    )
    return 0
