"""`hairbot view`: a browser viewer (viser) of the combing scene and a run, dataset, episode or arm track.

    hairbot view out/sim                      # a `hairbot sim --out` folder
    hairbot view out/episode --port 8081      # a `hairbot demo --out` folder
    hairbot view out/dataset                  # a `hairbot data generate` folder
    hairbot view plan.json                    # a `hairbot execute --json` plan; also execution logs (.jsonl)
    hairbot view scenes/combing.xml           # the scene alone

It serves on 127.0.0.1 (this machine only) until Ctrl-C. From a laptop, forward the port over SSH and open
http://localhost:8080:   ssh -N -L 8080:127.0.0.1:8080 user@server
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="serve a browser viewer of the scene and a run, dataset, episode or arm track",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("path", type=Path, help="sim output, dataset or episode folder, .jsonl log, plan .json, or .xml")
    p.add_argument("--port", type=int, default=8080, help="TCP port (default 8080)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    p.add_argument(
        "--color-by",
        default="depth",
        choices=("depth", "displacement"),
        help="initial hair colouring (switchable in the page)",
    )
    p.add_argument(
        "--frame",
        type=int,
        default=0,
        help="frame to open at (a dataset's transition i, the `hairbot data show --index`, is frames 2i and 2i+1)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import importlib.util
    import signal
    import threading

    from hairbot.errors import ConfigError

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: expected 0..65535, got {args.port}")
    if importlib.util.find_spec("viser") is None:
        raise ConfigError('hairbot view needs viser, a hairbot dependency: pip install -e ".[test]"')
    from hairbot.viewer.app import ViewerConfig, check_port_free, serve
    from hairbot.viewer.source import open_source

    config = ViewerConfig(host=args.host, port=args.port, color_by=args.color_by, start_frame=args.frame)
    config.validate()
    check_port_free(args.host, args.port)
    source = open_source(args.path)
    if not 0 <= args.frame < len(source):
        raise ConfigError(f"--frame: expected 0 <= frame < {len(source)} ({source.kind} {args.path}), got {args.frame}")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    serve(source, config, stop)
    return 0
