"""`hairbot replay`: re-run a run log (written by `hairbot execute --execute`) in the MuJoCo scene, headless.

    hairbot replay hairbot-runs/run-20261221-160000.jsonl --out out/replay
    hairbot replay run.jsonl --out out/replay --frames 12 --camera overview

Writes OUT/replay.png (top row: the commanded configuration at evenly spaced instants; bottom row: what the
arm reported at the same instants; the reason the run stopped in the title) and OUT/replay.json (targets,
reports, the tool tip's closest approach to the head model, the worst tracking error, contacts with the scene,
the stop reason), and prints one line with the same. The log format is `hairbot.executors.runlog`.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="re-run a run log of the real arm in the MuJoCo scene and write a PNG strip",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("log", type=Path, help="run log (JSON lines) from `hairbot execute --execute`")
    p.add_argument("--out", type=Path, required=True, help="folder for replay.png and replay.json")
    p.add_argument("--frames", type=int, default=8, help="instants in the strip (default 8)")
    p.add_argument("--camera", default="side", help="scene camera: front | side | overview | wrist (default side)")
    p.add_argument("--size", default="240x200", metavar="WxH", help="frame size in pixels (default 240x200)")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    from hairbot.errors import ConfigError

    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size: expected WxH in pixels (e.g. 240x200), got {text!r}") from None
    return width, height


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_output_dir

    width, height = _size(args.size)
    check_output_dir(args.out)
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless; must precede the first MuJoCo import

    from hairbot.executors.replay import ReplayConfig, clearance_line, replay_run
    from hairbot.executors.runlog import read_run_log
    from hairbot.files import save_png

    record = read_run_log(args.log)
    config = ReplayConfig(frames=args.frames, camera=args.camera, width=width, height=height)
    result = replay_run(record, config)
    args.out.mkdir(parents=True, exist_ok=True)
    save_png(args.out / "replay.png", result.strip)
    summary = {"log": str(args.log), **result.summary()}
    (args.out / "replay.json").write_text(json.dumps(summary, indent=1))
    print(clearance_line(result))
    print(f"wrote {args.out}/replay.png and replay.json")
    return 0
