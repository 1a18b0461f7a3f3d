"""`hairbot train`: train a dynamics phase; a JSON summary on stdout, progress on stderr.

    hairbot train toy --out out/toy                                      # the plumbing check, CPU seconds
    hairbot train pretrain --config pretrain-cpu --data out/data --out out/pre
    hairbot train dynamics --config '{"preset": "dynamics-cpu", "pretrained": "out/pre"}' --data out/data --out out/dyn
    hairbot train pretrain --config pretrain --data DIR --out RUN --device cuda --resume
    hairbot train v-unet --config v-unet-cpu --data out/data --out out/vunet            # baselines, end to end
    hairbot train pc-gnn --config pc-gnn-cpu --data out/data --out out/pcgnn
    hairbot train pretrain --config '{"preset": "pretrain-cpu", "model": "v-1layer-cpu-small"}' ...  # V-1layer
    torchrun --standalone --nproc-per-node 2 -m hairbot.cli train toy --out out/toy2

--config is a preset name (toy, pretrain-cpu, pretrain, dynamics-cpu, dynamics, v-unet-cpu, v-unet, pc-gnn-cpu,
pc-gnn), a JSON file of TrainConfig fields or an inline JSON object; {"preset": NAME, ...} overrides a preset.
Its `model` names the dynamics model preset (`hairbot.dynamics.presets`: cpu-small, paper, tiny; the
baselines v-film-SIZE and v-1layer-SIZE for pretrain/dynamics, v-unet-SIZE for v-unet, pc-gnn-SIZE for
pc-gnn): the dataset must be on that model's grid (cpu-small: generate it with
--config holding {"grid": {"shape": [32, 32, 64], "voxel_m": 0.0105, "origin_m": [-0.168, -0.184, -0.5]}};
paper: the default grid). --steps and --device override the
config; a resumed run may change them (and the log/checkpoint/eval intervals), nothing else. The run folder
gets config.json, log.csv, loss.png and checkpoints/ (see hairbot/dynamics/training/checkpoint.py).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

PHASE_NAMES = ("toy", "pretrain", "dynamics", "v-unet", "pc-gnn")
"""hairbot.dynamics.training.PHASES, named here so that building the parser does not import torch."""
DEFAULT_CONFIGS = {
    "toy": "toy",
    "pretrain": "pretrain-cpu",
    "dynamics": "dynamics-cpu",
    "v-unet": "v-unet-cpu",
    "pc-gnn": "pc-gnn-cpu",
}
"""--config of each phase when not given."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train the learned dynamics: pretrain, then dynamics; the v-unet and pc-gnn baselines (toy: plumbing)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("phase", choices=PHASE_NAMES, help="what to train")
    parser.add_argument("--config", default=None, help="preset name, JSON file or inline JSON (default: per phase)")
    parser.add_argument("--data", type=Path, default=None, help="dataset folder (hairbot data generate); toy: unused")
    parser.add_argument("--out", type=Path, required=True, help="run folder (created)")
    parser.add_argument("--resume", action="store_true", help="continue from the run folder's newest checkpoint")
    parser.add_argument("--device", default=None, help="cpu | cuda (= cuda:$LOCAL_RANK) | cuda:N (default: config)")
    parser.add_argument("--steps", type=int, default=None, help="optimiser steps in total (default: config)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def check_data_dir(path: Path | None, phase: str) -> Path | None:
    """--data names an existing folder (required but for the toy phase)."""
    from hairbot.errors import ConfigError

    if path is None:
        if phase != "toy":
            raise ConfigError(f"--data: phase {phase!r} needs a dataset folder (from `hairbot data generate`)")
        return None
    if not path.exists():
        raise ConfigError(f"--data {path}: no such folder")
    if not path.is_dir():
        raise ConfigError(f"--data {path}: is a file, not a dataset folder")
    return path


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_count, check_output_dir

    check_count(args.steps, "--steps", 1)
    data = check_data_dir(args.data, args.phase)
    out = check_output_dir(args.out)

    from hairbot.dynamics.training.config import load_config
    from hairbot.dynamics.training.distributed import barrier_all, resolve_device, teardown_distributed
    from hairbot.dynamics.training.loop import check_run_dir, train
    from hairbot.dynamics.training.phases import make_phase

    config = load_config(args.config if args.config is not None else DEFAULT_CONFIGS[args.phase])
    changes = {k: v for k, v in (("steps", args.steps), ("device", args.device)) if v is not None}
    config = config.replace(**changes) if changes else config
    resolve_device(config.device)
    check_run_dir(out, config, args.resume, task=args.phase)
    phase = make_phase(args.phase, data, config)
    try:
        summary = train(
            phase.make_task,
            phase.train_set,
            config,
            out,
            eval_set=phase.eval_set,
            resume=args.resume,
            progress=not args.no_progress,
        )
    except BaseException:
        teardown_distributed()
        raise
    if summary["world_size"] == 1:
        teardown_distributed()
        print(json.dumps(summary, indent=2))
        sys.stdout.flush()
        return 0
    # A torchrun worker whose run is saved: every rank meets, rank 0 prints, and the process ends without the
    # C++ teardown of the process group, which can abort a rank at exit (gloo, seen on a loaded 2-core CPU
    # about once in 50 runs) after the work is done.
    barrier_all()
    if _rank() == 0:
        print(json.dumps(summary, indent=2))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _rank() -> int:
    return int(os.environ.get("RANK", "0"))
