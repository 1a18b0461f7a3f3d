"""`hairbot controller-sim`: a simulated UFactory 850 controller for xarm-python-sdk, in the foreground.

    hairbot controller-sim                      # 127.0.0.1: commands on 502, reports on 30001-30003 (root)
    hairbot execute --stroke scenes/strokes/example_stroke.json --robot-ip 127.0.0.1 --execute --yes

    hairbot controller-sim --fault stuck:40:1 --fault stall:300   # faults, to see the watchdog act by hand

It prints one line saying where it listens and runs until Ctrl-C (or `kill PID`: SIGTERM). The SDK's ports are
fixed, so an SDK client needs `--port-offset 0` (the default) and the server root rights for port 502;
`--port-offset N` shifts every port by N, for other clients. The model (first-order lag, joint limits,
mode/state machine, errors) is `hairbot.robot.controller_sim.controller`.

Faults (`--fault KIND:N[:ARG]`, repeatable), each when the N-th servo target arrives:
    error:N:CODE    the controller raises error CODE (31: collision) and stops the arm
    stuck:N:JOINT   joint JOINT (1-6) stops following its targets (jammed, or held by an obstacle)
    stall:N         the report stream stops (the connections stay open)
    drop:N          every client connection is closed (a pulled cable)
    estop:N         the emergency stop button is pressed (motors off until the simulator restarts)
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "controller-sim",
        help="run a simulated xArm controller that the real xArm SDK can connect to",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument(
        "--port-offset", type=int, default=0, help="add this to every port (the xArm SDK only reaches offset 0)"
    )
    p.add_argument("--lag-ms", type=float, default=20.0, help="time constant of the joints' first-order lag (ms)")
    p.add_argument("--report-hz", type=float, default=5.0, help="report packets per second (default 5)")
    p.add_argument(
        "--q-start",
        default=None,
        metavar="Q1,...,Q6",
        help="joint angles at start-up in radians (default: the home pose)",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND:N[:ARG]",
        help="inject a fault at the N-th servo target: error:N:CODE, stuck:N:JOINT, stall:N, drop:N, estop:N",
    )
    p.set_defaults(func=run)


FAULTS = ("error", "stuck", "stall", "drop", "estop")
"""The `--fault` kinds."""


def parse_fault(text: str) -> tuple[str, int, int | None]:
    """'stuck:40:2' -> ('stuck', 40, 2): kind, servo target count, argument (error code or joint 1-6)."""
    from hairbot.errors import ConfigError

    parts = text.split(":")
    usage = "expected KIND:N[:ARG] with KIND in " + ", ".join(FAULTS)
    if parts[0] not in FAULTS or len(parts) not in (2, 3):
        raise ConfigError(f"--fault {text!r}: {usage}")
    try:
        numbers = [int(v) for v in parts[1:]]
    except ValueError:
        raise ConfigError(f"--fault {text!r}: {usage} (N and ARG integers)") from None
    kind, count, arg = parts[0], numbers[0], (numbers[1] if len(numbers) > 1 else None)
    needs_arg = kind in ("error", "stuck")
    if count < 1 or needs_arg != (arg is not None):
        raise ConfigError(f"--fault {text!r}: {usage}; N >= 1, ARG for error (code) and stuck (joint) only")
    if kind == "stuck" and not 1 <= arg <= 6:
        raise ConfigError(f"--fault {text!r}: expected a joint 1..6, got {arg}")
    if kind == "error" and not 1 <= arg <= 255:
        raise ConfigError(f"--fault {text!r}: expected an error code 1..255, got {arg}")
    return kind, count, arg


def install_faults(server, faults: list[tuple[str, int, int | None]]) -> None:
    """Arm each parsed fault on the server's controller."""
    controller = server.controller
    actions = {
        "error": lambda arg: lambda: controller.inject_error(arg),
        "stuck": lambda arg: lambda: controller.stick_joint(arg - 1),
        "stall": lambda arg: controller.pause_reports,
        "drop": lambda arg: server.drop_clients,
        "estop": lambda arg: controller.press_emergency_stop,
    }
    for kind, count, arg in faults:
        controller.after_servo_commands(count, actions[kind](arg))


def _config(args: argparse.Namespace):
    from hairbot.errors import ConfigError
    from hairbot.robot.controller_sim import ControllerConfig

    if not (0 <= args.port_offset <= 65535 - 30003):
        raise ConfigError(f"--port-offset: expected 0..{65535 - 30003}, got {args.port_offset}")
    if not (args.report_hz > 0):
        raise ConfigError(f"--report-hz: expected a rate > 0, got {args.report_hz}")
    kwargs = {"lag_tau_s": args.lag_ms / 1000.0, "report_period_s": 1.0 / args.report_hz}
    if args.q_start is not None:
        try:
            kwargs["q0_rad"] = tuple(float(v) for v in args.q_start.split(","))
        except ValueError:
            raise ConfigError(f"--q-start: expected 6 comma-separated radians, got {args.q_start!r}") from None
    config = ControllerConfig(**kwargs)
    config.validate()
    return config


def run(args: argparse.Namespace, stop: threading.Event | None = None) -> int:
    """Serve until Ctrl-C or SIGTERM (or until `stop` is set, for tests)."""
    from hairbot.robot.controller_sim import ControllerSimServer, SimulatedController

    faults = [parse_fault(text) for text in getattr(args, "fault", [])]
    server = ControllerSimServer(SimulatedController(_config(args)), host=args.host, port_offset=args.port_offset)
    install_faults(server, faults)
    server.start()
    stop = stop or threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():  # `kill PID` (a background job ignores Ctrl-C)
        previous = signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    try:
        q = ", ".join(f"{math.degrees(v):.1f}" for v in server.controller.q)
        print(f"{server.describe()}; arm at ({q}) deg; Ctrl-C to stop", flush=True)
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    print("controller-sim: stopped", file=sys.stderr)
    return 0
