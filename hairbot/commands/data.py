"""`hairbot data`: generate the synthetic combing dataset, summarise it, render a transition.

    hairbot data generate --preset cpu-small --styles long_straight_middle,pixie --motions 20 --out DIR
    hairbot data generate --preset paper --styles train --motions 1000 --out DIR --device cuda:0 --shard 0/4
    hairbot data info DIR [--json OUT]
    hairbot data show DIR --index 3 --out transition.png

Multi-GPU and multi-node runs (torchrun, SLURM) are in hairbot/data/generate.py's docstring.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path

from hairbot.files import read_json_object


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "data",
        help="generate, summarise and render the combing dataset",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="data_command", required=True)

    gen = sub.add_parser("generate", help="generate (or resume) a dataset")
    gen.add_argument("--preset", default="cpu-small", help="simulator preset: cpu-small | paper | physical")
    gen.add_argument("--styles", required=True, help="comma-separated hairstyles, or train | unseen | all")
    gen.add_argument("--motions", type=int, required=True, help="strokes per style")
    gen.add_argument("--out", type=Path, required=True, help="dataset folder (created; rerun to resume)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--shard", default=None, help="i/n: do every n-th unit from the i-th (default: $RANK/$WORLD_SIZE)")
    gen.add_argument("--device", default="cpu", help="cpu | cuda:0 | cuda (= cuda:$LOCAL_RANK)")
    gen.add_argument(
        "--kinematic-only",
        action="store_true",
        help="drive the hair with the sampled stroke, not the checked arm trajectory (same checks)",
    )
    gen.add_argument("--worlds", type=int, default=None, help="hair worlds per unit (batched in one solver)")
    gen.add_argument("--strands", type=int, default=None, help="strands per hairstyle (default from the preset)")
    gen.add_argument("--vertices", type=int, default=None, help="vertices per strand (default from the preset)")
    gen.add_argument(
        "--config",
        default=None,
        help="GenerateConfig fields to override, inline JSON or a JSON file (nested: sim, sampler, filters, grid)",
    )
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")
    gen.set_defaults(func=run_generate)

    info = sub.add_parser("info", help="counts per style and split, filter statistics")
    info.add_argument("root", type=Path, help="dataset folder")
    info.add_argument("--json", type=Path, default=None, help="also write the statistics as JSON here")
    info.set_defaults(func=run_info)

    show = sub.add_parser("show", help="render one kept transition (before, motion, after, difference) to PNG")
    show.add_argument("root", type=Path, help="dataset folder")
    show.add_argument("--index", type=int, default=0, help="transition index over all styles (manifest order)")
    show.add_argument("--out", type=Path, required=True, help="PNG to write")
    show.add_argument("--scale", type=int, default=3, help="pixels per voxel")
    show.set_defaults(func=run_show)


def run_generate(args: argparse.Namespace) -> int:
    from hairbot.data.config import preset_config
    from hairbot.data.generate import generate_dataset, print_summary

    overrides = {} if args.config is None else read_json_object(args.config, "--config", "GenerateConfig fields")
    for key, value in (("worlds", args.worlds), ("strands", args.strands), ("vertices", args.vertices)):
        if value is not None:
            overrides[key] = value
    if args.kinematic_only:
        overrides["tool_path"] = "stroke"
    config = preset_config(
        args.preset, styles=parse_styles(args.styles), motions=args.motions, seed=args.seed, **overrides
    )
    summary = generate_dataset(
        config,
        args.out,
        shard=resolve_shard(args.shard),
        device=resolve_device(args.device),
        progress=not args.no_progress,
    )
    print_summary(summary)
    return 0


def parse_styles(text: str) -> tuple[str, ...]:
    """--styles: 'a,b' or a split name ('train', 'unseen', 'all') -> style names, in order, each once."""
    from hairbot.errors import ConfigError
    from hairbot.hair.styles import STYLE_NAMES, TRAIN_STYLES, UNSEEN_STYLES

    groups = {"train": TRAIN_STYLES, "unseen": UNSEEN_STYLES, "all": STYLE_NAMES}
    names: list[str] = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        names.extend(groups.get(part, (part,)))
    if not names:
        raise ConfigError(
            f"--styles: expected comma-separated style names or one of {sorted(groups)}, received {text!r}"
        )
    return tuple(dict.fromkeys(names))


def parse_shard(text: str) -> tuple[int, int]:
    """--shard: 'i/n' -> (i, n) with 0 <= i < n."""
    from hairbot.errors import ConfigError

    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ConfigError(f"--shard: expected i/n (e.g. 0/4), received {text!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"--shard: expected 0 <= i < n, received {text!r}")
    return i, n


def resolve_shard(text: str | None, environ: Mapping[str, str] = os.environ) -> tuple[int, int]:
    """The worker's (i, n): --shard if given, else torchrun's RANK / WORLD_SIZE, else (0, 1)."""
    if text is not None:
        return parse_shard(text)
    if "WORLD_SIZE" in environ:
        return parse_shard(f"{environ.get('RANK', '0')}/{environ['WORLD_SIZE']}")
    return 0, 1


def resolve_device(device: str, environ: Mapping[str, str] = os.environ) -> str:
    """--device: 'cuda' -> 'cuda:$LOCAL_RANK' (0 without it); other names unchanged."""
    return f"cuda:{environ.get('LOCAL_RANK', '0')}" if device == "cuda" else device


def run_info(args: argparse.Namespace) -> int:
    from hairbot.data.store import dataset_info, write_json

    info = dataset_info(args.root)
    u = info["units"]
    missing = f" (missing: {', '.join(u['missing'][:5])}{' ...' if len(u['missing']) > 5 else ''})"
    print(f"{info['root']}: {u['complete']}/{u['expected']} units complete" + (missing if u["missing"] else ""))
    header = f"{'':36} {'units':>5} {'strokes':>7} {'states':>6} {'candidates':>10} {'kept':>6}"
    print(header)
    rows = [(f"split {sp}", e) for sp, e in info["splits"].items()] + [
        (f"  {s} ({e['split']})", e) for s, e in info["styles"].items()
    ]
    for label, e in rows + [("total", info["totals"])]:
        print(
            f"{label:36} {e['units']:>5} {e['strokes']:>7} {e['valid_states']:>6} {e['candidates']:>10} "
            f"{e['transitions']:>6}"
        )
    t = info["totals"]
    print("filtered: " + (", ".join(f"{k} {v}" for k, v in t["filtered"].items()) or "none"))
    print("rejected strokes: " + (", ".join(f"{k} {v}" for k, v in t["rejected_strokes"].items()) or "none"))
    if args.json is not None:
        write_json(args.json, info)
    return 0


def run_show(args: argparse.Namespace) -> int:
    import numpy as np

    from hairbot.data.dataset import TransitionDataset
    from hairbot.errors import ConfigError
    from hairbot.hair.render import tile
    from hairbot.state.grid import HairState
    from hairbot.stroke import Stroke
    from hairbot.viz import render_comparison, render_motion, render_state, save_png

    data = TransitionDataset(args.root, split="all", motion_map=False)
    if not 0 <= args.index < len(data):
        raise ConfigError(f"--index: expected 0 <= index < {len(data)} (kept transitions), received {args.index}")
    item = data[args.index]
    grid = data.shards.grid

    def state(prefix: str) -> HairState:
        return HairState(
            occupancy=item[f"{prefix}occupancy"].numpy(), orientation=item[f"{prefix}orientation"].numpy(), grid=grid
        )

    before, after = state(""), state("next_")
    motion = Stroke(
        tips=item["key_tips"].double().numpy(),
        axes=item["key_axes"].double().numpy(),
        duration_s=max(float(item["duration_s"]), 1e-3),
    )
    path, row = data.locate(args.index)
    top = tile(
        [
            render_state(before, scale=args.scale, title=f"#{args.index} before"),
            render_motion(before, motion, scale=args.scale),
            render_state(after, scale=args.scale, title="after"),
        ],
        columns=3,
    )
    diff = render_comparison(before, after, scale=args.scale, titles=("before", "after"))
    image = np.full((top.shape[0] + diff.shape[0], max(top.shape[1], diff.shape[1]), 3), 255, np.uint8)
    image[: top.shape[0], : top.shape[1]] = top
    image[top.shape[0] :, : diff.shape[1]] = diff
    save_png(args.out, image)
    print(
        f"{args.out}: transition {args.index} = {path.name} row {row} ({item['style']}, "
        f"{float(item['duration_s']):.2f} s of combing)",
        file=sys.stdout,
    )
    return 0
