"""Run logs: one JSON object per line, written while a real (or simulated) arm runs, read back by `hairbot replay`.

Every line has `t` (seconds since the log was opened, on the executor's clock) and `kind`:

    header       format "hairbot-runlog", version 1, created_utc (ISO 8601), executor, ip
    config       xarm (XArmConfig), watchdog (WatchdogConfig), limits (ControllerLimitsConfig or null)
    calibration  what the run relied on: T_flange_camera, T_base_head (4x4 lists), their source and errors
    plan         the checked trajectory: rate_hz, t [T] s, q [T][6] rad, segments, checks (SafetyReport
                 rows: rule, passed, value, limit, unit, bound, sample, detail), passed
    call         an SDK call other than the stream: name, args, code (its return code; null if it raised)
    command      a streamed joint target: k (sample index), q [6] rad
    state        what the arm said: q [6] rad, error, warn, state; source "report" (a report packet), "poll"
                 (the watchdog's get_servo_angle while streaming) or "read" (the measured start)
    check        a check made while running: rule, passed, value, limit, unit, detail. Rules: head_motion,
                 tip_clearance_planned, controller_limits, start_offset, controller_error, a watchdog rule
                 that tripped, and `watchdog` once per report the watchdog evaluated (value: the tracking
                 error, rad; report_time s; tip_clearance_m)
    stop         why the run ended: completed, reason ("" if completed), samples_sent, recovered_to_safe_pose,
                 trip (the watchdog's, or null)

Non-finite numbers are written as null. `RunLog` is thread-safe (the SDK reports arrive on its own thread);
`read_run_log` parses a log back into arrays and raises `RunLogError` naming the line that is malformed.
"""

from __future__ import annotations

import datetime
import json
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hairbot.errors import HairbotError

FORMAT = "hairbot-runlog"
"""The header's `format` value."""
VERSION = 1
"""The header's `version` value (this module reads exactly this version)."""
KINDS = ("header", "config", "calibration", "plan", "call", "command", "state", "check", "stop")
"""Every line kind, in the order a run usually writes them."""


class RunLogError(HairbotError):
    """A run log cannot be written or read (missing, not a hairbot run log, a malformed line)."""


def _plain(value: Any) -> Any:
    """JSON-ready: numpy -> lists and floats, non-finite floats -> None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


class RunLog:
    """Writes a run log at `path` (parent folders created). clock: the executor's time source, s."""

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.perf_counter):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("w")
        except OSError as exc:
            raise RunLogError(f"run log {self.path}: cannot write ({exc.strerror or exc})") from None
        self._clock = clock
        self._t0 = clock()
        self._lock = threading.Lock()

    def set_clock(self, clock: Callable[[], float]) -> None:
        """Use another time source from now on (keeps the elapsed time continuous)."""
        with self._lock:
            elapsed = self._clock() - self._t0
            self._clock = clock
            self._t0 = clock() - elapsed

    def write(self, kind: str, **fields: Any) -> None:
        """Append one line of `kind` (one of KINDS) with `fields`."""
        if kind not in KINDS:
            raise RunLogError(f"run log: expected a kind in {KINDS}, got {kind!r}")
        with self._lock:
            if self._file.closed:
                return
            line = {"t": round(self._clock() - self._t0, 6), "kind": kind, **_plain(fields)}
            self._file.write(json.dumps(line, separators=(",", ":")) + "\n")

    def header(self, executor: str, ip: str) -> None:
        """The first line: format, version, when, which executor and arm."""
        created = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        self.write("header", format=FORMAT, version=VERSION, created_utc=created, executor=executor, ip=ip)

    def flush(self) -> None:
        """Push the lines written so far to the file."""
        with self._lock:
            if not self._file.closed:
                self._file.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        with self._lock:
            if not self._file.closed:
                self._file.close()

    def __enter__(self) -> "RunLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_plan(log: RunLog, checked) -> None:
    """A `plan` line for a `hairbot.robot.plan.CheckedTrajectory`: rate, samples, segments, safety checks."""
    tr = checked.trajectory
    segments = [{"label": s.label, "start": s.start, "stop": s.stop} for s in tr.segments]
    checks = [c.to_json() for c in checked.report.checks]
    log.write("plan", rate_hz=tr.rate_hz, t=tr.t, q=tr.q, segments=segments, checks=checks, passed=checked.passed)


@dataclass
class RunRecord:
    """A run log read back. Arrays: command_t [K] s, command_k [K], command_q [K, 6] rad; state_t [R] s,
    state_q [R, 6] rad, state_error [R]."""

    header: dict
    config: dict = field(default_factory=dict)
    calibration: list = field(default_factory=list)
    plan: dict | None = None
    calls: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    stop: dict | None = None
    command_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    command_k: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    command_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    state_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    state_error: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    state_source: list = field(default_factory=list)  # [R] "report" | "poll" | "read"

    @property
    def stop_reason(self) -> str:
        """'completed', the abort reason, or 'no stop line (the run was cut off)'."""
        if self.stop is None:
            return "no stop line (the run was cut off)"
        return "completed" if self.stop.get("completed") else str(self.stop.get("reason", ""))


def read_run_log(path: str | Path) -> RunRecord:
    """Parse a run log (see the module docstring) -> RunRecord. Raises RunLogError on a missing file, a file
    that is not a version-1 hairbot run log, or a malformed line (named by its number)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise RunLogError(f"run log {path}: cannot read ({exc.strerror or exc})") from None
    record: RunRecord | None = None
    commands, states = [], []
    for number, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            line = json.loads(text)
            kind = line["kind"]
        except (ValueError, KeyError, TypeError):
            raise RunLogError(f"run log {path}, line {number}: expected a JSON object with a 'kind'") from None
        if record is None:
            if kind != "header" or line.get("format") != FORMAT:
                raise RunLogError(f"run log {path}: line 1 is not a {FORMAT} header (got kind {kind!r})")
            if line.get("version") != VERSION:
                raise RunLogError(f"run log {path}: expected version {VERSION}, got {line.get('version')!r}")
            record = RunRecord(header=line)
            continue
        try:
            if kind == "command":
                commands.append((float(line["t"]), int(line["k"]), [float(v) for v in line["q"]]))
            elif kind == "state":
                states.append(
                    (float(line["t"]), [float(v) for v in line["q"]], int(line.get("error") or 0), line.get("source"))
                )
            elif kind == "config":
                record.config = line
            elif kind == "calibration":
                record.calibration.append(line)
            elif kind == "plan":
                record.plan = line
            elif kind == "call":
                record.calls.append(line)
            elif kind == "check":
                record.checks.append(line)
            elif kind == "stop":
                record.stop = line
            elif kind not in KINDS:
                raise KeyError(kind)
        except (KeyError, TypeError, ValueError):
            raise RunLogError(f"run log {path}, line {number}: malformed {kind!r} line") from None
    if record is None:
        raise RunLogError(f"run log {path}: empty (expected a {FORMAT} header line)")
    if commands:
        record.command_t = np.array([c[0] for c in commands])
        record.command_k = np.array([c[1] for c in commands], dtype=int)
        record.command_q = np.array([c[2] for c in commands], dtype=np.float64).reshape(-1, 6)
    if states:
        record.state_t = np.array([s[0] for s in states])
        record.state_q = np.array([s[1] for s in states], dtype=np.float64).reshape(-1, 6)
        record.state_error = np.array([s[2] for s in states], dtype=int)
        record.state_source = [s[3] or "report" for s in states]
    return record
