"""`hairbot execute`: plan a stroke on the UFactory 850 (IK, timing, safety checks) and, if asked, run it.

    hairbot execute --stroke stroke.json                       # dry run from the home pose: checks + timing
    hairbot execute --stroke stroke.json --json plan.json      # ... and write the plan
    hairbot execute --stroke stroke.json --robot-ip 192.168.1.185             # dry run from the arm's pose
    hairbot execute --stroke stroke.json --robot-ip 192.168.1.185 --execute   # move the arm (asks first)
    hairbot execute ... --execute --log run.jsonl --calibration hand_eye.json # ... logging to run.jsonl
    hairbot replay run.jsonl --out out/replay                  # look at a run afterwards (PNG strip)
    hairbot execute --stroke stroke.json --sim --style short_crop --out out/sim  # run it in the hair scene

Only `--execute` together with `--robot-ip` moves a real arm, after a confirmation prompt unless `--yes`.
Every such run writes a run log (JSON lines, `hairbot.executors.runlog`): to `--log`, or by default to
hairbot-runs/run-<UTC time>.jsonl. While streaming, a watchdog stops the arm and turns its motors off when the
reported joints leave the commanded path, the reports stall, or the tool tip enters the head model; Ctrl-C
does the same. The controller's own limits (collision sensitivity, reduced-mode speed caps) are set and read
back first (docs/real-arm.md).
A check that fails or a pose that cannot be reached exits with status 2 and a one-line reason (the JSON, if
asked for, is still written when planning got as far as the checks).

JSON document (--json OUT):
    T_head_base   4x4, the arm base in the head frame
    T_flange_tip  4x4, the tool tip in the flange frame
    t             [T] seconds, per sample (fixed rate `rate_hz`)
    q             [T][6] radians, joint1..joint6 (`joint_names`)
    checks        one object per rule: rule, passed, skipped, value (worst), limit, bound ("max": value <=
                  limit, "min": value >= limit), unit, sample, detail
    also: frame, joint_names, rate_hz, duration_s, segments (approach/descent/stroke/retreat sample ranges),
          passed, timing (per segment: speed, ramp, stretch and what limited it), timings_s (planning wall
          time), q_start, stroke, executed (null, or the execution result)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hairbot.errors import ConfigError

SIM_STRANDS, SIM_VERTICES = 200, 32
"""Size of the hairstyle `--sim` puts on the mannequin."""
MOVED_M = 0.005
"""--sim reports the strands whose farthest vertex moved more than this."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "execute",
        help="plan a stroke on the UFactory 850, check it, optionally run it",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--stroke", type=Path, required=True, help="stroke file (JSON, head frame; see hairbot.stroke)")
    p.add_argument("--robot-ip", default=None, help="controller IP: plan from the arm's measured configuration")
    p.add_argument("--execute", action="store_true", help="move the real arm (needs --robot-ip)")
    p.add_argument(
        "--sim",
        action="store_true",
        help="execute in the simulated scene (MuJoCo arm + Warp hair) instead of a dry run",
    )
    p.add_argument("--style", default="short_crop", help="--sim: hairstyle preset on the mannequin")
    p.add_argument("--device", default="cpu", help="--sim: Warp device of the hair (cpu | cuda:0)")
    p.add_argument("--out", type=Path, default=None, help="--sim: write the hair before/after (.npz, .png) here")
    p.add_argument("--yes", action="store_true", help="do not ask before moving the arm")
    p.add_argument(
        "--log", type=Path, default=None, help="--execute: the run log (default hairbot-runs/run-<UTC time>.jsonl)"
    )
    p.add_argument(
        "--arm-config",
        type=Path,
        default=None,
        help="--robot-ip: XArmConfig fields as JSON (watchdog thresholds, controller limits; docs/real-arm.md)",
    )
    p.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="--execute: a calibration JSON (hand-eye, head pose) to record in the run log",
    )
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write the plan and checks here")
    p.add_argument("--rate-hz", type=float, default=100.0, help="control rate of the trajectory (default 100)")
    p.add_argument(
        "--q-start",
        default=None,
        metavar="Q1,...,Q6",
        help="start configuration in radians for a dry run without --robot-ip (default: home)",
    )
    p.add_argument("--no-progress", action="store_true", help="--sim: no progress bar (on stderr)")
    p.set_defaults(func=run)


def make_xarm_executor(ip: str, config=None):
    """The executor for a real arm (a module-level hook so tests can inject a fake SDK); config: an XArmConfig
    (default: the defaults, at `ip`)."""
    from hairbot.executors import XArmConfig, XArmExecutor

    return XArmExecutor(config or XArmConfig(ip=ip))


def _arm_config(path: Path | None, ip: str):
    """`--arm-config FILE` -> XArmConfig at `ip` (None without the option)."""
    if path is None:
        return None
    from hairbot.executors.xarm_config import xarm_config_from_json

    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"--arm-config {path}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise ConfigError(f"--arm-config {path}: not JSON ({exc})") from None
    return xarm_config_from_json(doc, ip=ip or "")


def _q_start(text: str | None, robot):
    import numpy as np

    if text is None:
        return robot.home_q
    try:
        q = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ConfigError(f"--q-start: expected 6 comma-separated numbers (radians), got {text!r}") from None
    if q.shape != (6,):
        raise ConfigError(f"--q-start: expected 6 comma-separated numbers (radians), got {len(q)}")
    return q


def _check_arguments(args: argparse.Namespace) -> None:
    """Everything about the arguments that can fail, before any planning or simulation."""
    from hairbot.commands.args import check_device, check_output_dir, check_output_file

    if args.execute and not args.robot_ip:
        raise ConfigError("--execute needs --robot-ip (the arm to move); without both this is a dry run")
    if args.sim and args.robot_ip:
        raise ConfigError("--sim runs the simulated arm; it cannot be combined with --robot-ip")
    if args.q_start is not None and args.robot_ip:
        raise ConfigError("--q-start is for dry runs without an arm; with --robot-ip the start is measured")
    if not args.rate_hz > 0:
        raise ConfigError(f"--rate-hz: expected a control rate > 0 Hz, got {args.rate_hz}")
    if args.out is not None and not args.sim:
        raise ConfigError("--out is where --sim writes the hair before/after; add --sim (or leave --out out)")
    if (args.log is not None or args.calibration is not None) and not args.execute:
        raise ConfigError("--log and --calibration are for runs on the arm; add --execute (with --robot-ip)")
    check_output_file(args.log, "--log")
    if args.calibration is not None:
        _calibration(args.calibration)
    if args.arm_config is not None and not args.robot_ip:
        raise ConfigError("--arm-config configures the real arm; add --robot-ip")
    _arm_config(args.arm_config, args.robot_ip)
    if args.q_start is not None:
        _q_start(args.q_start, None)
    check_output_file(args.json, "--json")
    check_output_dir(args.out)
    if args.sim:
        from hairbot.hair.styles import style_config

        style_config(args.style, num_strands=SIM_STRANDS, num_vertices=SIM_VERTICES)
        check_device(args.device)


def run(args: argparse.Namespace) -> int:
    from hairbot.stroke import Stroke

    _check_arguments(args)
    stroke = Stroke.load(args.stroke)

    import numpy as np

    from hairbot.robot.model import default_robot
    from hairbot.robot.plan import PlanConfig, plan_stroke
    from hairbot.robot.timing import TimingConfig

    robot = default_robot()
    executor = None
    try:
        if args.robot_ip:
            config = _arm_config(args.arm_config, args.robot_ip)
            executor = make_xarm_executor(args.robot_ip, config) if config else make_xarm_executor(args.robot_ip)
            executor.connect()
            q0 = executor.read_joint_positions()
            print(f"arm at {args.robot_ip}: q = {np.round(q0, 4).tolist()} rad")
        else:
            q0 = _q_start(args.q_start, robot)
        config = PlanConfig(timing=TimingConfig(rate_hz=args.rate_hz))
        checked = plan_stroke(stroke, q0, robot=robot, config=config, raise_on_violation=False)
        _print_plan(stroke, checked)
        doc = checked.to_json()
        doc.update(q_start=np.asarray(q0).tolist(), stroke=str(args.stroke), executed=None)
        if not checked.passed:
            _write(args.json, doc)
            checked.report.raise_if_failed()  # one-line SafetyViolation -> exit 2
        if args.sim:
            doc["executed"] = _run_in_sim(checked, args)
            _write(args.json, doc)
            return 0 if doc["executed"]["completed"] else 2
        if not args.execute:
            print("dry run: all checks passed; nothing moved" + ("" if args.robot_ip else " (no --robot-ip)"))
            _write(args.json, doc)
            return 0
        if not args.yes and not _confirm(args.robot_ip, checked):
            _write(args.json, doc)
            print("not confirmed; nothing moved")
            return 1
        from hairbot.executors import ExecutionError
        from hairbot.executors.runlog import RunLog

        log_path = args.log or _default_log_path()
        run_log = RunLog(log_path)
        executor.attach_run_log(run_log, _calibration(args.calibration) if args.calibration else None)
        try:
            result = executor.execute(checked)
        except KeyboardInterrupt:
            raise ExecutionError(
                f"interrupted by the operator (Ctrl-C): arm stopped, motors off; run log {log_path}"
            ) from None
        finally:
            run_log.close()
        print(f"wrote run log {log_path}")
        doc["executed"] = result.to_json()
        _write(args.json, doc)
        if not result.completed:
            where = "reached the safe pose" if result.recovered_to_safe_pose else "arm stopped"
            raise ExecutionError(
                f"aborted after {result.samples_sent} of {len(checked.t)} samples: {result.aborted_reason} ({where})"
            )
        print(f"executed {result.samples_sent} samples in {result.duration_s:.2f} s")
        return 0
    finally:
        if executor is not None:
            executor.disconnect()


def _default_log_path() -> Path:
    import datetime

    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%d-%H%M%S")
    return Path("hairbot-runs") / f"run-{stamp}.jsonl"


def _calibration(path: Path) -> dict:
    """A calibration file: a JSON object (e.g. `hairbot.robot.calibration.HandEyeResult.to_json()`)."""
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"--calibration {path}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise ConfigError(f"--calibration {path}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"--calibration {path}: expected a JSON object, got {type(doc).__name__}")
    return {"source": str(path), **doc}


def _run_in_sim(checked, args: argparse.Namespace) -> dict:
    import numpy as np
    from tqdm import tqdm

    from hairbot.executors.sim import SimExecutor
    from hairbot.hair.io import save_hair
    from hairbot.hair.render import render_views, save_png
    from hairbot.hair.styles import make_hairstyle
    from hairbot.scene.hair_scene import HairScene

    hair = make_hairstyle(args.style, num_strands=SIM_STRANDS, num_vertices=SIM_VERTICES)
    scene = HairScene(hair, device=args.device)
    scene.set_arm_qpos(checked.q[0])
    steps = int(np.ceil(checked.t[-1] / scene.dt))
    with tqdm(total=steps, desc="sim", unit="step", disable=args.no_progress, file=sys.stderr) as bar:
        result = SimExecutor(scene, on_step=lambda k: bar.update(1)).execute(checked)
    force = np.linalg.norm(result.data["hair_force_n"], axis=1)
    moved = np.linalg.norm(result.data["hair"].positions - hair.positions, axis=-1).max(axis=-1) > MOVED_M
    print(sim_report_line(result.completed, result.aborted_reason, force, moved))
    if args.out is not None:
        save_hair(hair, args.out / "hair_before.npz")
        save_hair(result.data["hair"], args.out / "hair_after.npz")
        save_png(args.out / "hair_before.png", render_views(hair.positions))
        save_png(args.out / "hair_after.png", render_views(result.data["hair"].positions))
        print(f"wrote {args.out}/hair_before|after.npz|png")
    return result.to_json() | {"max_hair_force_n": float(force.max())}


def sim_report_line(completed: bool, reason: str, force_n, moved) -> str:
    """The line `--sim` prints: outcome, steps (one per entry of `force_n`, the hair force magnitude per step,
    N), the largest force in mN and how many strands (`moved`, bool per strand) moved."""
    import numpy as np

    force_n, moved = np.asarray(force_n, dtype=float), np.asarray(moved, dtype=bool)
    peak = float(force_n.max()) if force_n.size else 0.0
    return (
        f"sim: {'completed' if completed else 'ABORTED: ' + reason}; {force_n.size} steps, max hair force "
        f"{format_force(peak)}, {int(moved.sum())} of {moved.size} strands moved > {MOVED_M * 1000:g} mm"
    )


def format_force(newton: float) -> str:
    """A hair force (N) printed in mN, the scale the comb meets: "1.896 mN", "0.031 mN", "4.2e-03 mN", "0 mN"."""
    mn = float(newton) * 1000.0
    if mn == 0.0:
        return "0 mN"
    return f"{mn:.3f} mN" if abs(mn) >= 0.01 else f"{mn:.1e} mN"


def _confirm(ip: str, checked) -> bool:
    prompt = (
        f"Move the UFactory 850 at {ip} through {len(checked.t)} samples ({checked.trajectory.duration_s:.1f} s)? "
        "Type 'yes' to continue: "
    )
    try:
        return input(prompt).strip().lower() in ("y", "yes")
    except EOFError:
        return False


def _write(path: Path | None, doc: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    print(f"wrote {path}")


def _print_plan(stroke, checked) -> None:
    import numpy as np

    tr = checked.trajectory
    length = float(np.linalg.norm(np.diff(stroke.tips, axis=0), axis=1).sum())
    parts = ", ".join(f"{s.label} {(s.stop - s.start) / tr.rate_hz:.2f} s" for s in tr.segments)
    ms = {k: v * 1000 for k, v in checked.timings_s.items()}
    print(f"stroke: {len(stroke.tips)} poses, {length * 100:.1f} cm, nominal {stroke.duration_s:.2f} s")
    print(f"trajectory: {len(tr)} samples at {tr.rate_hz:g} Hz, {tr.duration_s:.2f} s ({parts})")
    for label, info in checked.timing_info.items():
        if info.get("stretch", 1.0) > 1.0 + 1e-6:
            print(f"  {label} slowed x{info['stretch']:.2f} ({info.get('limited_by') or 'limits'})")
    print(
        f"planning: {ms['total']:.1f} ms (IK {ms['ik']:.1f}, timing {ms['timing']:.1f}, safety {ms['safety']:.1f}); "
        f"{checked.ik_iterations} IK iterations"
    )
    print("checks:")
    for line in checked.report.lines():
        print("  " + line)
    sys.stdout.flush()
