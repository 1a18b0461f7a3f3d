"""The `hairbot` command. Thin: each subcommand lives in `hairbot/commands/<name>.py`, which exposes
`register(subparsers)` adding its parser with `set_defaults(func=run)`.

Building the parser imports no heavy package (Warp, MuJoCo, torch, OpenCV, zarr, the simulator): each command
imports what it needs when it runs, so `--help` answers at once. Machine-readable output goes to stdout;
progress bars and logs to stderr. Warp is quiet unless `--verbose`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hairbot.errors import HairbotError

SUBCOMMANDS = (
    "sim",
    "demo",
    "styles",
    "show",
    "view",
    "execute",
    "replay",
    "controller_sim",
    "perceive",
    "data",
    "train",
    "eval",
)
"""Modules under hairbot.commands, in the order `hairbot --help` lists them."""


def build_parser() -> argparse.ArgumentParser:
    from hairbot.commands.args import add_verbose_argument

    parser = argparse.ArgumentParser(prog="hairbot", description="Robot hair care: simulate, plan, execute.")
    add_verbose_argument(parser)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"hairbot.commands.{name}").register(sub)
    for command in sub.choices.values():
        _add_verbose_everywhere(command)
    return parser


def _add_verbose_everywhere(parser: argparse.ArgumentParser) -> None:
    """`--verbose` after the subcommand too (`hairbot sim --verbose ...`), without overriding one given before it."""
    from hairbot.commands.args import add_verbose_argument

    if not any("--verbose" in action.option_strings for action in parser._actions):
        add_verbose_argument(parser, default=argparse.SUPPRESS)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_verbose_everywhere(child)


def main(argv: list[str] | None = None) -> int:
    from hairbot.commands.args import configure_warp_output

    args = build_parser().parse_args(argv)
    configure_warp_output(verbose=bool(getattr(args, "verbose", False)))
    try:
        return int(args.func(args) or 0)
    except HairbotError as exc:
        print(f"hairbot {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
