"""`XArmExecutor`: streams a checked joint trajectory to a UFactory arm through xarm-python-sdk.

XArmExecutor protocol (every SDK call's return code is checked; any non-zero code, or a non-zero
`error_code` reported by the controller while streaming, aborts):

    head_monitor.check(): the head has not moved since planning (else re-plan through `replan`, or refuse), and
       the planned tool tip stays out of the head at its measured pose (else refuse)
    connect() -> register_report_callback(...)                        (every report feeds the watchdog)
    -> set_collision_sensitivity, set_reduced_max_tcp_speed, set_reduced_max_joint_speed, set_reduced_mode
       -> get_reduced_states + the next report: every limit reads back as set (`controller_limits`)
    -> clean_error() -> clean_warn() -> motion_enable(enable=True) -> set_mode(1) -> set_state(0)
    -> a report packet has arrived; get_servo_angle(is_radian=True): the arm is at the trajectory's first sample
    -> set_servo_angle_j(angles_deg, is_radian=False) once per sample, at the trajectory's rate, each after
       `Watchdog.check` passed (`watchdog`: tracking, stalled reports, controller error, tool tip vs head);
       get_servo_angle(is_radian=True) every `watchdog.poll_every` samples, for the watchdog
    -> set_mode(0) -> set_state(0)                                     (back to position mode)
    -> release_report_callback -> disconnect()                         (disconnect only if we connected)

The stream sends exactly the checked samples, in order, at the trajectory clock `t0 + t[k]`; a sample is never
sent sooner than `min_send_interval_fraction * dt` after the previous one (no catch-up bursts after a hiccup),
and the run aborts if the stream falls `max_lateness_s` behind. So what the controller receives is the checked
position sequence at (at most) the checked rate.

An SDK exception counts as a failed call. A watchdog trip (other than a controller error) or Ctrl-C stops the
arm (set_state(4)) and then turns the motors off (motion_enable(False)): the arm is not where it should be, or
the operator wants it still, so it is never moved automatically. Ctrl-C while streaming is caught by a SIGINT
handler (installed on the main thread for the stream only), so it never lands inside an SDK call; the
executor stops the arm, writes the log, and re-raises KeyboardInterrupt.

On abort (a failed call, a controller error): set_state(4) (stop). If the stream had started and
`retreat_on_abort` is set: clean_error, clean_warn, motion_enable, set_mode(0), set_state(0) and a slow
controller-planned joint move (`set_servo_angle(..., wait=True)`) to the safe pose: the trajectory's first
sample unless `safe_pose_rad` is given (the arm was there, at rest, before the stream began); without
`retreat_on_abort` the motors are turned off. If any recovery call fails, or the controller still reports an
error, the arm is stopped again and its motors turned off. An abort before the first sample
(a setup call failed, or the arm is not at the trajectory's start) only stops: the arm has not moved for us,
so it is not moved now.

Run log: with `run_log` (`hairbot.executors.runlog.RunLog`) every call, target, report, check and the reason
the run stopped is written as JSON lines (format in runlog's docstring); `hairbot replay` reads it back.

Messages: a failed call says what its code means (`describe_code`), and a controller error or warning names its
code and the SDK's title for it (`describe_controller_code`, from the SDK's own table, x_code.py). `connect()`
on an unreachable controller raises a one-line `ExecutionError` naming the IP and what to check.

The SDK's plumbing (its return codes, the controller's code titles, keeping its prints quiet) is in
`hairbot.executors.xarm_sdk`.

Units: the SDK's default unit follows `XArmAPI(is_radian=False)` (degrees). We never rely on it: every call
that takes or returns angles passes `is_radian` explicitly (targets are converted rad -> deg with numpy, and
the measured angles are requested in radians); the report callback's joints come in the SDK's default unit,
which is read from `default_is_radian` and converted.
"""

from __future__ import annotations

import math
import signal
import socket
import threading
import time
from dataclasses import asdict
from typing import Any, Callable

import numpy as np

from hairbot.errors import ConfigError
from hairbot.executors.base import ExecutionError, ExecutionResult, Executor
from hairbot.executors.controller_limits import (
    LimitsNotVerified,
    apply_controller_limits,
    check_trajectory_against_caps,
)
from hairbot.executors.preflight import Refusal, check_head, check_planned_tip, check_start
from hairbot.executors.runlog import RunLog, write_plan
from hairbot.executors.watchdog import Report, Watchdog, WatchdogTrip
from hairbot.executors.xarm_config import POSITION_MODE, SERVO_MODE, XArmConfig
from hairbot.executors.xarm_reports import ReportFeed, ReportFeedError
from hairbot.executors.xarm_sdk import (  # noqa: F401  (API_CODES, SDK_LOGGER, quiet_sdk: importable from here)
    API_CODES,
    SDK_LOGGER,
    _default_sdk_factory,
    describe_code,
    describe_controller_code,
    quiet_sdk,
)
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.plan import CheckedTrajectory

_Abort = Refusal  # a failed call or check: its `reason` is the run's aborted_reason


class _Trip(Exception):
    """The watchdog asked to stop (stop, then motors off; never an automatic move)."""

    def __init__(self, trip: WatchdogTrip):
        super().__init__(trip.reason)
        self.trip = trip
        self.reason = trip.reason


class XArmExecutor(Executor):
    """Streams a checked trajectory to a UFactory 850 through xarm-python-sdk in servo mode (mode 1).

    sdk: an `XArmAPI`-like object (injected in tests); if None, one is created from `config.ip` by
    `sdk_factory`. The executor connects it if it is not connected, and then disconnects it after each
    `execute`. clock/sleep: time sources (injected in tests). run_log: where to write the run (optional).
    calibration: what the run relies on (hand-eye, head pose), written to the log. head_monitor: an object
    whose `check()` returns a `hairbot.robot.head_pose.HeadMotion` (re-registers the head before each
    stroke); replan: called with (checked, motion) when the head moved, returns the trajectory to run instead
    (None: refuse). The watchdog's clearance rule uses the head model at the latest measured head pose
    (`T_base_head`), or at the planned one without a monitor.
    """

    name = "xarm"

    def __init__(
        self,
        config: XArmConfig | None = None,
        sdk: Any = None,
        sdk_factory: Callable[[str], Any] = _default_sdk_factory,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
        run_log: RunLog | None = None,
        calibration: dict | None = None,
        head_monitor: Any = None,
        replan: Callable[[CheckedTrajectory, Any], CheckedTrajectory | None] | None = None,
    ):
        self.config = config or XArmConfig()
        self.config.validate()
        if sdk is None and not self.config.ip:
            raise ConfigError("XArmExecutor: expected config.ip (the controller address) or an sdk object, got neither")
        self._sdk = sdk
        self._connected_here = False
        self._factory = sdk_factory
        self._clock = clock
        self._sleep = sleep
        self.run_log: RunLog | None = None
        self.calibration: dict | None = None
        self.attach_run_log(run_log, calibration)
        self.head_monitor = head_monitor
        self.replan = replan
        self.T_base_head: np.ndarray | None = None  # the head pose the watchdog uses (None: the planned one)
        self.log: list[str] = []
        self._feed: ReportFeed | None = None
        self._sent = 0

    def attach_run_log(self, run_log: RunLog | None, calibration: dict | None = None) -> None:
        """Write every later `execute` to `run_log` (on this executor's clock), with `calibration` in it."""
        self.run_log = run_log
        self.calibration = calibration
        if run_log is not None:
            run_log.set_clock(self._clock)

    # -- SDK plumbing ------------------------------------------------------------------------------------------
    @property
    def sdk(self) -> Any:
        if self._sdk is None:
            self._sdk = self._factory(self.config.ip)
        return self._sdk

    def _write(self, kind: str, **fields: Any) -> None:
        if self.run_log is not None:
            self.run_log.write(kind, **fields)

    def _call(self, name: str, *args, **kwargs) -> Any:
        """Call an SDK method, log it, and abort on a non-zero return code (int, or the first item of a tuple)."""
        try:
            result = getattr(self.sdk, name)(*args, **kwargs)
        except Exception:
            self._write("call", name=name, args=_jsonable(args, kwargs), code=None)
            raise
        code = result[0] if isinstance(result, (tuple, list)) else result
        self.log.append(f"{name} -> {code}")
        self._write("call", name=name, args=_jsonable(args, kwargs), code=code)
        if code is not None and code != 0:
            raise _Abort(f"{name} returned code {code} ({self._explain(code)})")
        return result

    def _explain(self, code: int) -> str:
        """What the code means, and the controller's error/warning or the lost connection behind it."""
        text = describe_code(code)
        if not getattr(self.sdk, "connected", True):
            return f"{text}: lost the connection to the controller at {self.config.ip or 'its address'}"
        if code in (1, 2) and callable(getattr(self.sdk, "get_err_warn_code", None)):
            try:  # the report stream may not have brought the new code yet: ask
                self.sdk.get_err_warn_code()
            except Exception:
                pass
        error, warn = getattr(self.sdk, "error_code", 0), getattr(self.sdk, "warn_code", 0)
        if code in (1, 2, 9) and (error or warn):
            return f"{text}: {describe_controller_code(error, warn)}"
        return text

    def connect(self) -> None:
        """Connect the SDK object if it is not connected yet (then this executor also disconnects it)."""
        sdk = self.sdk
        if not getattr(sdk, "connected", False):
            default_timeout = socket.getdefaulttimeout()
            try:
                sdk.connect()
                problem = "" if getattr(sdk, "connected", False) else "the SDK reports no connection"
            except Exception as exc:  # the SDK raises a bare Exception('connect socket failed'), ...
                problem = str(exc) or type(exc).__name__
            finally:  # the SDK sets a process-wide 1 s default socket timeout: give the process its own back
                socket.setdefaulttimeout(default_timeout)
            self.log.append("connect" + (f" failed: {problem}" if problem else ""))
            self._write("call", name="connect", args={}, code=1 if problem else 0)
            if problem:
                ip = self.config.ip or "the controller"
                raise ExecutionError(
                    f"xarm: cannot connect to the controller at {ip} ({problem}): check the Ethernet cable, that "
                    f"{ip} is the controller's address and that the controller is switched on"
                )
            self._connected_here = True

    def disconnect(self) -> None:
        """Disconnect if this executor connected (idempotent)."""
        if self._sdk is not None and getattr(self, "_connected_here", False):
            self._sdk.disconnect()
            self.log.append("disconnect")
            self._connected_here = False

    def read_joint_positions(self) -> np.ndarray:
        """Measured joint angles, rad [6] (asks the SDK for radians explicitly)."""
        try:
            _, angles = self._call("get_servo_angle", is_radian=True)
        except _Abort as exc:
            raise ExecutionError(f"xarm: reading the joint angles failed: {exc.reason}") from None
        except Exception as exc:  # the SDK raised (a lost connection, ...): one line, not a traceback
            raise ExecutionError(f"xarm: reading the joint angles failed: the SDK raised {exc!r}") from None
        angles = np.asarray(angles, dtype=np.float64)[: uf850.NUM_JOINTS]
        if angles.shape != (uf850.NUM_JOINTS,) or not np.isfinite(angles).all():
            raise ExecutionError(f"xarm: expected 6 finite joint angles from get_servo_angle, got {angles!r}")
        self._write("state", q=angles, error=0, warn=0, state=0, source="read")
        return angles

    # -- execution ---------------------------------------------------------------------------------------------
    def _run(self, checked: CheckedTrajectory) -> ExecutionResult:
        cfg = self.config
        self.log = []
        self._feed = None
        started = self._clock()
        self._write_run_start()
        result: ExecutionResult | None = None
        trip: WatchdogTrip | None = None
        failure = "the run ended without a result"  # what the stop line says if an exception escapes
        try:
            checked = self._check_head(checked)
            self._write_plan(checked)
            self.connect()
            try:
                self._feed = ReportFeed(self.sdk, self._clock, self.run_log)
                self._start_feed()
                if cfg.limits is not None:
                    self._apply_limits(checked)
                enabled_at = self._clock()
                self._enable(SERVO_MODE, "before streaming")
                try:
                    self._feed.wait_first(enabled_at, cfg.watchdog.first_report_timeout_s)
                except ReportFeedError as exc:
                    raise _Abort(str(exc)) from None
                q_meas = self.read_joint_positions()
                self._check_start(checked, q_meas)
                self._stream(checked)
                self._call("set_mode", POSITION_MODE)
                self._call("set_state", 0)
                result = self._result(True, self._sent, started, "", None)
            except _Trip as exc:
                trip = exc.trip
                self._stop_and_disable(trip.reason)
                result = self._result(False, self._sent, started, trip.reason, None, trip)
                if trip.rule == "interrupted":
                    raise KeyboardInterrupt from None
            except KeyboardInterrupt:
                # Ctrl-C outside the stream (or without our handler): stop where it is, motors off, let it through.
                if result is None:
                    reason = "interrupted by the operator (Ctrl-C)"
                    self._stop_and_disable(reason)
                    result = self._result(False, self._sent, started, reason, None)
                raise
            except Exception as exc:  # _Abort, or anything the SDK raises (a lost connection, ...)
                reason = exc.reason if isinstance(exc, _Abort) else f"the SDK raised {exc!r}"
                if self._sent == 0:  # nothing streamed yet: the arm has not moved for us, so do not move it now
                    self._stop(reason)
                    recovered = None
                else:
                    recovered = self._abort(reason, checked)
                result = self._result(False, self._sent, started, reason, recovered)
        except _Abort as exc:  # refused before connecting (the head moved)
            result = self._result(False, 0, started, exc.reason, None)
        except BaseException as exc:  # cannot connect, Ctrl-C, ...: logged as the reason, then let through
            failure = str(exc) or type(exc).__name__
            raise
        finally:
            if self._feed is not None:
                self._feed.stop()
            self.disconnect()
            self._write_run_stop(result or self._result(False, self._sent, started, failure, None), trip)
        return result

    def _result(self, completed, sent, started, reason, recovered, trip: WatchdogTrip | None = None):
        data = {"watchdog_trip": trip} if trip is not None else {}
        return ExecutionResult(
            executor=self.name,
            completed=completed,
            samples_sent=sent,
            duration_s=self._clock() - started,
            aborted_reason=reason,
            recovered_to_safe_pose=recovered,
            log=list(self.log),
            data=data,
        )

    def _start_feed(self) -> None:
        try:
            self._feed.start()
        except ReportFeedError as exc:
            raise _Abort(str(exc)) from None

    def _write_run_start(self) -> None:
        self._sent = 0
        if self.run_log is None:
            return
        self.run_log.header(self.name, self.config.ip)
        self._write("config", xarm=_config_json(self.config))
        if self.calibration is not None:
            self._write("calibration", **self.calibration)

    def _write_plan(self, checked: CheckedTrajectory) -> None:
        """The trajectory about to run (after a re-plan, the new one)."""
        if self.run_log is not None:
            write_plan(self.run_log, checked)

    def _write_run_stop(self, result: ExecutionResult, trip: WatchdogTrip | None) -> None:
        if self.run_log is None:
            return
        self._write(
            "stop",
            completed=result.completed,
            reason=result.aborted_reason,
            samples_sent=result.samples_sent,
            recovered_to_safe_pose=result.recovered_to_safe_pose,
            trip=None if trip is None else trip.to_json(),
        )
        self.run_log.flush()

    def _check_head(self, checked: CheckedTrajectory) -> CheckedTrajectory:
        """Before moving: the head re-measured (re-plan or refuse if it moved), the plan's tip against it."""
        if self.head_monitor is None:
            return checked
        checked, self.T_base_head, replanned = check_head(
            self.head_monitor, self.replan, checked, self.validate, self._write
        )
        if replanned:
            self.log.append(f"re-planned: {replanned}")
        check_planned_tip(checked, self.T_base_head, self.config.watchdog.max_tip_penetration_m, self._write)
        return checked

    def _apply_limits(self, checked: CheckedTrajectory) -> None:
        limits = self.config.limits
        try:
            check_trajectory_against_caps(limits, checked.q, checked.trajectory.rate_hz)
            read = apply_controller_limits(self.sdk, limits, self._call, self._sleep)
        except LimitsNotVerified as exc:
            self._write(
                "check", rule="controller_limits", passed=False, value=None, limit=None, unit="", detail=str(exc)
            )
            raise _Abort(str(exc)) from None
        self.log.append("controller limits verified: " + ", ".join(f"{k}={v:g}" for k, v in read.items()))
        self._write(
            "check", rule="controller_limits", passed=True, value=None, limit=None, unit="", detail="", read=read
        )

    def _check_start(self, checked: CheckedTrajectory, q_meas: np.ndarray) -> None:
        check_start(checked, q_meas, self.config.start_tolerance_rad, self._write)

    def _stream(self, checked: CheckedTrajectory) -> int:
        """Send every sample at the trajectory's rate, each after the watchdog passed -> samples sent."""
        from hairbot.head import default_head
        from hairbot.robot.model import default_robot

        cfg = self.config
        tr = checked.trajectory
        robot = default_robot()
        T_base_head = self.T_base_head if self.T_base_head is not None else robot.T_base_head
        watchdog = Watchdog(cfg.watchdog, tr.q[0], default_head(), T_base_head, robot.T_flange_tip, len(tr))
        self._feed.attach(watchdog)
        targets_deg = np.degrees(np.asarray(tr.q))  # [T, 6] rad -> deg, explicit
        dt = 1.0 / tr.rate_hz
        min_interval = cfg.min_send_interval_fraction * dt
        poll = cfg.watchdog.poll_every
        previous = self._install_sigint(watchdog)
        try:
            t0 = self._clock()
            last_send = -math.inf
            worst = 0.0  # s, the stream's largest lateness
            for k in range(len(tr)):
                now = self._clock()
                trip = watchdog.check(now)
                if trip is not None:
                    self._write(
                        "check",
                        rule=trip.rule,
                        passed=False,
                        value=trip.value,
                        limit=trip.limit,
                        unit=trip.unit,
                        detail=trip.detail,
                    )
                    raise _Trip(trip)
                lateness = now - (t0 + tr.t[k])
                worst = max(worst, lateness)
                if lateness > cfg.max_lateness_s:
                    raise _Abort(f"streaming fell {lateness * 1000:.0f} ms behind at sample {k}")
                if now < last_send + min_interval:
                    self._sleep(last_send + min_interval - now)
                self._call_quiet("set_servo_angle_j", targets_deg[k].tolist(), is_radian=False, sample=k)
                last_send = self._clock()
                watchdog.on_command(k, last_send, tr.q[k])
                self._sent = k + 1
                self._write("command", k=k, q=tr.q[k])
                self._check_controller(f"at sample {k}")
                if poll and (k + 1) % poll == 0 and k + 1 < len(tr):
                    self._poll(watchdog, k)
                if k + 1 < len(tr):
                    wait = t0 + tr.t[k + 1] - self._clock()  # hold the trajectory's rate
                    if wait > 0:
                        self._sleep(wait)
            trip = watchdog.check(self._clock())  # the last report may have arrived after the last sample
            if trip is not None and trip.rule != "report_stalled":
                raise _Trip(trip)
        finally:
            self._restore_sigint(previous)
            self.log.append(f"stream: {self._sent} of {len(tr)} samples sent, max lateness {worst * 1000:.1f} ms")
            watchdog.write_evaluations(self._write)
            self.log.append(watchdog.summary())
        return self._sent

    def _poll(self, watchdog: Watchdog, k: int) -> None:
        """Read the joints (radians, explicitly) for the watchdog; a failed read aborts."""
        code, angles = self.sdk.get_servo_angle(is_radian=True)
        if code != 0:
            self._write("call", name="get_servo_angle", args={"sample": k}, code=code)
            raise _Abort(f"get_servo_angle returned code {code} after sample {k} ({self._explain(code)})")
        q = np.asarray(angles, dtype=np.float64)[: uf850.NUM_JOINTS]
        watchdog.on_report(Report(self._clock(), q, source="poll"))
        self._write("state", q=q, error=0, warn=0, state=0, source="poll")

    def _install_sigint(self, watchdog: Watchdog) -> Any:
        """Route Ctrl-C to the watchdog while streaming (main thread only) -> the previous handler."""
        if threading.current_thread() is not threading.main_thread():
            return None
        return signal.signal(signal.SIGINT, lambda signum, frame: watchdog.interrupt())

    def _restore_sigint(self, previous: Any) -> None:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)

    def _enable(self, mode: int, where: str) -> None:
        """Clear errors and warnings, enable the motors, enter `mode`, ready state; then wait `settle_s` and
        check the controller reports no error."""
        self._call("clean_error")
        self._call("clean_warn")
        self._call("motion_enable", enable=True)
        self._call("set_mode", mode)
        self._call("set_state", 0)
        self._sleep(self.config.settle_s)
        self._check_controller(where, refresh=True)

    def _call_quiet(self, name: str, *args, sample: int, **kwargs) -> None:
        """Like _call for the per-sample stream (logs only failures, to keep the log short)."""
        code = getattr(self.sdk, name)(*args, **kwargs)
        if code != 0:
            self.log.append(f"{name} -> {code} at sample {sample}")
            self._write("call", name=name, args={"sample": sample}, code=code)
            raise _Abort(f"{name} returned code {code} at sample {sample} ({self._explain(code)})")

    def _check_controller(self, where: str, refresh: bool = False) -> None:
        """Abort if the controller reports an error. The SDK's `error_code` comes from the report stream (a few
        Hz), so after clean_error it can still hold the old code: `refresh` asks the controller first."""
        if refresh and callable(getattr(self.sdk, "get_err_warn_code", None)):
            self.sdk.get_err_warn_code()
        error = getattr(self.sdk, "error_code", 0)
        if error:
            self.log.append(f"error_code {error} {where}")
            self._write(
                "check",
                rule="controller_error",
                passed=False,
                value=error,
                limit=0,
                unit="",
                detail=f"{describe_controller_code(error)} {where}",
            )
            raise _Abort(f"controller error_code {error} {where} ({describe_controller_code(error)})")

    def _stop(self, reason: str) -> None:
        """set_state(4): stop the arm now (attempted whatever the SDK raises)."""
        self.log.append(f"abort: {reason}")
        self._try("set_state", 4)

    def _stop_and_disable(self, reason: str) -> None:
        """Stop the arm (set_state(4)), then turn its motors off (motion_enable(False)); each attempted."""
        self._stop(reason)
        self._try("motion_enable", enable=False)

    def _try(self, name: str, *args, **kwargs) -> None:
        """Call an SDK method whatever happens (stopping): log its code, or what it raised."""
        call = f"{name}({', '.join([*map(repr, args), *(f'{k}={v!r}' for k, v in kwargs.items())])})"
        try:
            code = getattr(self.sdk, name)(*args, **kwargs)
            self.log.append(f"{call} -> {code}")
            self._write("call", name=name, args=_jsonable(args, kwargs), code=code)
        except Exception as exc:
            self.log.append(f"{call} raised {exc!r}")
            self._write("call", name=name, args=_jsonable(args, kwargs), code=None, raised=repr(exc))

    def _abort(self, reason: str, checked: CheckedTrajectory) -> bool | None:
        """Stop; then, if configured, recover and move slowly to the safe pose, else turn the motors off.
        -> recovered (None: not tried). A failed recovery stops the arm again and turns its motors off."""
        self._stop(reason)
        if not self.config.retreat_on_abort:
            self._try("motion_enable", enable=False)
            return None
        pose = self.config.safe_pose_rad
        safe = np.asarray(pose if pose is not None else checked.trajectory.q[0])
        try:
            self._enable(POSITION_MODE, "before the move to the safe pose")
            self._call(
                "set_servo_angle",
                angle=np.degrees(safe).tolist(),
                speed=self.config.safe_speed_deg_s,
                mvacc=self.config.safe_acc_deg_s2,
                is_radian=False,
                wait=True,
            )
        except Exception as exc:
            reason = exc.reason if isinstance(exc, _Abort) else repr(exc)
            self.log.append(f"recovery failed: {reason}; the arm stays stopped")
            self._stop_and_disable("recovery failed")
            return False
        self.log.append("reached the safe pose")
        return True


def _jsonable(args: tuple, kwargs: dict) -> dict:
    """An SDK call's arguments for the run log."""
    out = {f"arg{i}": a for i, a in enumerate(args)}
    out.update(kwargs)
    return out


def _config_json(config: XArmConfig) -> dict:
    doc = asdict(config)
    doc["start_tolerance_rad"] = float(doc["start_tolerance_rad"])
    return doc
