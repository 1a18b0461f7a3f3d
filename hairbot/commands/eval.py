"""`hairbot eval dynamics | planning`: the dynamics models' Table I on a dataset's held-out transitions, and
the planners' closed-loop success rates (Table II).

    hairbot eval dynamics --models identity,cpu-small --data out/cpu-small/unseen --json out/table1.json
    hairbot eval dynamics --models identity,out/dyn --data DIR --split unseen --limit 200 --device cuda
    hairbot eval planning --quick --json out/table2_quick.json
    hairbot eval planning --methods mppi,rule_based --cases easy,medium,hard --seeds 5 --json out/table2.json

Each model predicts every transition's next state from its state and key poses; CD_point, Err_ori and
CD_strand (mean and 90th percentile, near the motion; 2,000 points a side) against the true next state, as
means over the transitions with bootstrap confidence intervals (`hairbot.dynamics.evaluation`). --models takes
"identity" (next = current), a shipped name (`hairbot.dynamics.weights.SHIPPED`) or a weights folder / run folder
(`hairbot train` output). The JSON report goes to --json and stdout; the table to stderr.

`eval planning` runs one closed-loop episode (`hairbot demo`'s) per method, unseen hairstyle, case and seed
(`hairbot.planning.evaluation`); --quick is a few-minute CPU check of the protocol (2 styles, the easy case,
one seed, small hair).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="evaluate the learned dynamics: Table I on held-out transitions",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="what", required=True)
    dyn = sub.add_parser("dynamics", help="one-step prediction quality of dynamics models (Table I)")
    dyn.add_argument("--models", required=True, help="comma-separated: identity, shipped names, weight folders")
    dyn.add_argument("--data", type=Path, required=True, help="dataset folder (hairbot data generate)")
    dyn.add_argument("--split", default="unseen", help="unseen (default) | train | all")
    dyn.add_argument("--limit", type=int, default=None, help="at most this many transitions, spread evenly")
    dyn.add_argument("--points", type=int, default=2000, help="points per state (default 2000, the paper's)")
    dyn.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples (default 1000; 0: none)")
    dyn.add_argument("--device", default="cpu", help="torch device of the learned models: cpu | cuda | cuda:N")
    dyn.add_argument("--json", type=Path, default=None, help="also write the report here")
    dyn.add_argument("--no-progress", action="store_true", help="no progress bar")
    dyn.set_defaults(func=run_dynamics)

    plan = sub.add_parser("planning", help="closed-loop success rates of the planners (Table II)")
    plan.add_argument("--quick", action="store_true", help="2 unseen styles, easy case, 1 seed, small hair")
    plan.add_argument("--methods", default="mppi,rule_based", help="comma-separated: mppi, rule_based")
    plan.add_argument("--styles", default=None, help="comma-separated hairstyles (default: 5 unseen ones)")
    plan.add_argument("--cases", default=None, help="comma-separated: easy, medium, hard (default: all)")
    plan.add_argument("--seeds", type=int, default=None, help="episode seeds 0..N-1 (default 5)")
    plan.add_argument("--steps", type=int, default=None, help="planning steps per episode at most")
    plan.add_argument("--dynamics", default=None, help="MPPI's model: simulator | identity | learned")
    plan.add_argument("--model", default=None, help="with --dynamics learned: weights name or folder")
    plan.add_argument("--json", type=Path, default=None, help="also write the report here")
    plan.add_argument("--no-progress", action="store_true", help="no progress bar")
    plan.set_defaults(func=run_planning)


def load_models(names: str, data_root: Path, device: str) -> dict:
    """{name: model} for --models; "identity" gets the dataset's grid."""
    from hairbot.data.dataset import dataset_grid
    from hairbot.data.store import read_manifest
    from hairbot.dynamics.learned import LearnedDynamics
    from hairbot.dynamics.protocol import IdentityDynamics
    from hairbot.errors import ConfigError

    chosen = [n.strip() for n in names.split(",") if n.strip()]
    if not chosen:
        raise ConfigError("--models: expected at least one model name")
    models = {}
    for name in chosen:
        if name == "identity":
            models[name] = IdentityDynamics(grid=dataset_grid(read_manifest(data_root)["config"]))
        else:
            models[name] = LearnedDynamics.load(name, device=device)
    return models


def run_dynamics(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hairbot.commands.args import check_count, check_output_file
    from hairbot.commands.train import check_data_dir
    from hairbot.dynamics.evaluation import EvalConfig, evaluate, format_table

    check_data_dir(args.data, "dynamics")
    check_output_file(args.json, "--json")
    if args.limit is not None:
        check_count(args.limit, "--limit", 1)
    config = EvalConfig(split=args.split, limit=args.limit, points=args.points, bootstrap=args.bootstrap).validate()
    models = load_models(args.models, args.data, args.device)
    with tqdm(desc="eval", unit="transition", disable=args.no_progress, file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        report = evaluate(models, args.data, config, progress=progress)
    report["models"] = list(models)
    text = json.dumps(report, indent=1)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text)
    print(format_table(report), file=sys.stderr)
    print(text)
    return 0


def run_planning(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm import tqdm

    from hairbot.commands.args import check_count, check_output_file
    from hairbot.planning.evaluation import PlanningEvalConfig, evaluate_planning, quick_config

    check_output_file(args.json, "--json")
    for value, option in ((args.seeds, "--seeds"), (args.steps, "--steps")):
        if value is not None:
            check_count(value, option, 1)
    config = quick_config() if args.quick else PlanningEvalConfig()
    episode = config.episode
    for field, value in (("max_steps", args.steps), ("dynamics", args.dynamics), ("model", args.model)):
        if value is not None:
            episode = replace(episode, **{field: value})
    config = replace(
        config,
        methods=_names(args.methods) or config.methods,
        styles=_names(args.styles) or config.styles,
        cases=_names(args.cases) or config.cases,
        seeds=tuple(range(args.seeds)) if args.seeds else config.seeds,
        episode=episode,
    ).validate()
    total = len(config.episodes())
    with tqdm(total=total, desc="eval planning", unit="episode", disable=args.no_progress, file=sys.stderr) as bar:

        def on_episode(done: int, total: int, record: dict) -> None:
            bar.update(1)
            bar.set_postfix_str(f"{record['method']} {record['style']} {record['case']}")

        report = evaluate_planning(config, on_episode=on_episode)
    text = json.dumps(report, indent=1)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text)
    for row in report["rows"]:
        print(
            f"{row['method']:11s} {row['case']:7s} success {row['success_rate']:.2f} over {row['episodes']} "
            f"episode(s), final relative error {row['final_relative_error']:.3f}, "
            f"best {row['best_relative_error']:.3f}",
            file=sys.stderr,
        )
    print(text)
    return 0


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(n.strip() for n in (text or "").split(",") if n.strip())
