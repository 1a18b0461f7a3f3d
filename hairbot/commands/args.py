"""Argument helpers shared by the `hairbot` subcommands and the scripts in `tools/` and `scenes/`."""

from __future__ import annotations

import argparse
import json

from hairbot.sim.config import PRESET_SIZES


def sim_overrides(text: str) -> dict:
    """The tools' `--sim` argument (argparse type): SimConfig overrides as a JSON object."""
    value = json.loads(text)
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object of SimConfig fields, got {value!r}")
    return value


def add_demo_hair_arguments(parser: argparse.ArgumentParser) -> None:
    """--device, --preset, --style, --strands, --vertices: the options of the tools that run the demo stroke."""
    from hairbot.hair.styles import TRAIN_STYLES

    parser.add_argument("--device", default="cpu")
    parser.add_argument("--preset", default="cpu-small", choices=sorted(PRESET_SIZES))
    parser.add_argument("--style", default=TRAIN_STYLES[0])
    parser.add_argument("--strands", type=int, default=None)
    parser.add_argument("--vertices", type=int, default=None)
