"""`XArmExecutor`: streams a checked joint trajectory to a UFactory arm through xarm-python-sdk.

XArmExecutor protocol (every SDK call's return code is checked; any non-zero code, or a non-zero
`error_code` reported by the controller while streaming, aborts):

    connect() -> clean_error() -> clean_warn() -> motion_enable(enable=True) -> set_mode(1) -> set_state(0)
    -> get_servo_angle(is_radian=True): the arm must be at the trajectory's first sample
    -> set_servo_angle_j(angles_deg, is_radian=False) once per sample, at the trajectory's rate
    -> set_mode(0) -> set_state(0)                                     (back to position mode)
    -> disconnect()                                                    (only if this executor connected)

An SDK exception counts as a failed call. Ctrl-C while streaming stops the arm (set_state(4)) and re-raises.

On abort: set_state(4) (stop). If the stream had started and `retreat_on_abort` is set: clean_error, clean_warn,
motion_enable, set_mode(0), set_state(0) and a slow controller-planned joint move
(`set_servo_angle(..., wait=True)`) to the safe pose: the trajectory's first sample unless `safe_pose_rad` is
given (the arm was there, at rest, before the stream began). If any recovery call fails, or the controller
still reports an error, the arm stays stopped. An abort before the first sample (a setup call failed, or the
arm is not at the trajectory's start) only stops: the arm has not moved for us, so it is not moved now.

Messages: a failed call says what its code means (`describe_code`), and a controller error or warning names its
code and the SDK's title for it (`describe_controller_code`, from the SDK's own table, x_code.py). `connect()`
on an unreachable controller raises a one-line `ExecutionError` naming the IP and what to check.

The SDK prints to stdout (its version on import, the robot at connect, some state changes) and logs to a
stdout handler. `quiet_sdk()` sends all of it to the Python logger `hairbot.xarm_sdk` instead (silent unless
the application configures logging): the import runs with stdout redirected, and the SDK modules' `print` and
log handlers are replaced by ones that write to that logger.

Units: the SDK's default unit follows `XArmAPI(is_radian=False)` (degrees). We never rely on it: every call
that takes or returns angles passes `is_radian` explicitly (targets are converted rad -> deg with numpy, and
the measured angles are requested in radians).
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import socket
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from hairbot.errors import ConfigError
from hairbot.executors.base import ExecutionError, ExecutionResult, Executor
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.plan import CheckedTrajectory


@dataclass(kw_only=True)
class XArmConfig:
    """Connection and streaming settings of the real arm."""

    ip: str = ""
    """Controller IP address (required unless an SDK object is injected)."""
    start_tolerance_rad: float = math.radians(0.5)
    """The measured joint angles must match the trajectory's first sample within this (else: refuse)."""
    retreat_on_abort: bool = True
    """After an abort, try to move slowly (controller-planned) to the safe pose."""
    safe_pose_rad: tuple[float, ...] | None = None
    """Where to go on abort (6 joint angles, rad); None: the trajectory's first sample."""
    safe_speed_deg_s: float = 10.0
    """Joint speed of the move to the safe pose."""
    safe_acc_deg_s2: float = 100.0
    """Joint acceleration of the move to the safe pose."""
    settle_s: float = 0.1
    """Pause after set_mode/set_state (UFactory's examples wait before streaming)."""
    max_lateness_s: float = 0.05
    """Abort if the stream falls this far behind the trajectory clock."""

    def validate(self) -> None:
        if not (0 < self.start_tolerance_rad < 0.2):
            raise ConfigError(f"XArmConfig.start_tolerance_rad: expected in (0, 0.2), got {self.start_tolerance_rad}")
        if self.safe_pose_rad is not None:
            pose = np.asarray(self.safe_pose_rad, float)
            if pose.shape != (6,) or (pose < uf850.JOINT_LOWER).any() or (pose > uf850.JOINT_UPPER).any():
                raise ConfigError(
                    f"XArmConfig.safe_pose_rad: expected 6 angles inside the joint limits, got {self.safe_pose_rad!r}"
                )
        if not (0 < self.safe_speed_deg_s <= 30):
            raise ConfigError(f"XArmConfig.safe_speed_deg_s: expected in (0, 30], got {self.safe_speed_deg_s}")
        if not (0 < self.safe_acc_deg_s2 <= 500):
            raise ConfigError(f"XArmConfig.safe_acc_deg_s2: expected in (0, 500], got {self.safe_acc_deg_s2}")
        if not (0 <= self.settle_s <= 2):
            raise ConfigError(f"XArmConfig.settle_s: expected in [0, 2] s, got {self.settle_s}")
        if not (0 < self.max_lateness_s <= 1):
            raise ConfigError(f"XArmConfig.max_lateness_s: expected in (0, 1] s, got {self.max_lateness_s}")


POSITION_MODE = 0
"""xArm controller mode 0: position control, the controller plans moves (`set_servo_angle`)."""
SERVO_MODE = 1
"""xArm controller mode 1: servo motion, joint targets streamed with `set_servo_angle_j`."""


class _Abort(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


SDK_LOGGER = logging.getLogger("hairbot.xarm_sdk")
"""Where the SDK's prints and log records go (a NullHandler: silent unless the application logs)."""
SDK_LOGGER.addHandler(logging.NullHandler())

API_CODES = {
    -1: "not connected to the controller",
    -2: "the arm is not ready (motors off or not set to a state)",
    -8: "a joint target is out of range (SDK check)",
    -9: "the arm is stopped (emergency stop or state 4)",
    1: "the controller has an error",
    2: "the controller has a warning",
    3: "no reply from the controller in time",
    8: "could not send to the controller (connection lost)",
    9: "the arm is not ready to move (stopped, or the motors are off)",
    10: "the controller rejected the command",
    100: "timed out waiting for the motion to finish",
}
"""What the SDK's return codes mean (xarm/x3/code.py APIState and XCONF.UxbusState, whose notes are brief)."""


def describe_controller_code(error: int = 0, warn: int = 0) -> str:
    """'C31 Collision Caused Abnormal Current' (an error), 'W11 Current controller cache is full' (a warning):
    the code and the SDK's title for it (xarm/core/config/x_code.py)."""
    try:
        from xarm.core.config.x_code import ControllerErrorCodeMap, ControllerWarnCodeMap
    except ImportError:  # the SDK is not installed (tests with a fake)
        ControllerErrorCodeMap = ControllerWarnCodeMap = {}
    parts = []
    for letter, code, table in (("C", error, ControllerErrorCodeMap), ("W", warn, ControllerWarnCodeMap)):
        if code:
            title = table.get(code, table.get("other", {})).get("en", {}).get("title", "unknown code")
            parts.append(f"{letter}{code} {title}")
    return "; ".join(parts) or "no controller error or warning"


def describe_code(code: int) -> str:
    """What an SDK return code means, in a few words."""
    return API_CODES.get(code, "see the xArm SDK's API codes")


class _SdkPrint:
    """Stands in for `print` inside the SDK's modules: one log record per call."""

    def __call__(self, *args, sep=" ", end="\n", file=None, flush=False) -> None:
        SDK_LOGGER.info(sep.join(str(a) for a in args))


class _ToSdkLogger(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        SDK_LOGGER.handle(record)


_quiet_done = False


def quiet_sdk() -> None:
    """Import xarm-python-sdk with stdout redirected and send its prints and logs to SDK_LOGGER (idempotent)."""
    global _quiet_done
    if _quiet_done:
        return
    with contextlib.redirect_stdout(io.StringIO()):
        import xarm.wrapper  # noqa: F401  (prints SDK_VERSION at import)
    from xarm.core.utils import log as sdk_log

    for sdk_logger in (sdk_log.logger, sdk_log.origin_logger):
        sdk_logger.handlers = [_ToSdkLogger()]
        sdk_logger.propagate = False
    for name, module in list(sys.modules.items()):
        if name == "xarm" or name.startswith("xarm."):
            module.print = _SdkPrint()
    _quiet_done = True


def _default_sdk_factory(ip: str) -> Any:
    quiet_sdk()
    from xarm.wrapper import XArmAPI

    # do_not_open: we call connect() ourselves and check it; is_radian=False is the SDK default, stated here.
    return XArmAPI(ip, is_radian=False, do_not_open=True)


class XArmExecutor(Executor):
    """Streams a checked trajectory to a UFactory 850 through xarm-python-sdk in servo mode (mode 1).

    sdk: an `XArmAPI`-like object (injected in tests); if None, one is created from `config.ip` by
    `sdk_factory`. The executor connects it if it is not connected, and then disconnects it after each
    `execute`. clock/sleep: time sources (injected in tests).
    """

    name = "xarm"

    def __init__(
        self,
        config: XArmConfig | None = None,
        sdk: Any = None,
        sdk_factory: Callable[[str], Any] = _default_sdk_factory,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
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
        self.log: list[str] = []

    # -- SDK plumbing ------------------------------------------------------------------------------------------
    @property
    def sdk(self) -> Any:
        if self._sdk is None:
            self._sdk = self._factory(self.config.ip)
        return self._sdk

    def _call(self, name: str, *args, **kwargs) -> Any:
        """Call an SDK method, log it, and abort on a non-zero return code (int, or the first item of a tuple)."""
        result = getattr(self.sdk, name)(*args, **kwargs)
        code = result[0] if isinstance(result, (tuple, list)) else result
        self.log.append(f"{name} -> {code}")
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
        return angles

    # -- execution ---------------------------------------------------------------------------------------------
    def _run(self, checked: CheckedTrajectory) -> ExecutionResult:
        tr = checked.trajectory
        cfg = self.config
        self.log = []
        sent = 0
        started = self._clock()
        try:
            self.connect()
            try:
                self._enable(SERVO_MODE, "before streaming")
                q_meas = self.read_joint_positions()
                offset = float(np.abs(q_meas - tr.q[0]).max())
                if offset > cfg.start_tolerance_rad:
                    raise _Abort(
                        f"the arm is {math.degrees(offset):.2f} deg from the trajectory start (tolerance "
                        f"{math.degrees(cfg.start_tolerance_rad):.2f} deg); plan from the measured "
                        "configuration"
                    )
                targets_deg = np.degrees(np.asarray(tr.q))  # [T, 6] rad -> deg, explicit
                t0 = self._clock()
                for k in range(len(tr)):
                    lateness = self._clock() - (t0 + tr.t[k])
                    if lateness > cfg.max_lateness_s:
                        raise _Abort(f"streaming fell {lateness * 1000:.0f} ms behind at sample {k}")
                    self._call_quiet("set_servo_angle_j", targets_deg[k].tolist(), is_radian=False, sample=k)
                    sent += 1
                    self._check_controller(f"at sample {k}")
                    if k + 1 < len(tr):
                        wait = t0 + tr.t[k + 1] - self._clock()  # hold the trajectory's rate
                        if wait > 0:
                            self._sleep(wait)
                self._call("set_mode", POSITION_MODE)
                self._call("set_state", 0)
            except KeyboardInterrupt:
                # The operator stopped us: stop the arm where it is (no automatic move), then let Ctrl-C through.
                self._stop("interrupted by the operator")
                raise
            except Exception as exc:  # _Abort, or anything the SDK raises (a lost connection, ...)
                reason = exc.reason if isinstance(exc, _Abort) else f"the SDK raised {exc!r}"
                if sent == 0:  # nothing streamed yet: the arm has not moved for us, so do not move it now
                    self._stop(reason)
                    recovered = None
                else:
                    recovered = self._abort(reason, checked)
                return ExecutionResult(
                    executor=self.name,
                    completed=False,
                    samples_sent=sent,
                    duration_s=self._clock() - started,
                    aborted_reason=reason,
                    recovered_to_safe_pose=recovered,
                    log=list(self.log),
                )
        finally:
            self.disconnect()
        return ExecutionResult(
            executor=self.name,
            completed=True,
            samples_sent=sent,
            duration_s=self._clock() - started,
            log=list(self.log),
        )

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
            raise _Abort(f"{name} returned code {code} at sample {sample} ({self._explain(code)})")

    def _check_controller(self, where: str, refresh: bool = False) -> None:
        """Abort if the controller reports an error. The SDK's `error_code` comes from the report stream (a few
        Hz), so after clean_error it can still hold the old code: `refresh` asks the controller first."""
        if refresh and callable(getattr(self.sdk, "get_err_warn_code", None)):
            self.sdk.get_err_warn_code()
        error = getattr(self.sdk, "error_code", 0)
        if error:
            self.log.append(f"error_code {error} {where}")
            raise _Abort(f"controller error_code {error} {where} ({describe_controller_code(error)})")

    def _stop(self, reason: str) -> None:
        """set_state(4): stop the arm now (attempted whatever the SDK raises)."""
        self.log.append(f"abort: {reason}")
        try:
            code = self.sdk.set_state(4)
            self.log.append(f"set_state(4) -> {code}")
        except Exception as exc:
            self.log.append(f"set_state(4) raised {exc!r}")

    def _abort(self, reason: str, checked: CheckedTrajectory) -> bool | None:
        """Stop; then, if configured, recover and move slowly to the safe pose. -> recovered (None: not tried)."""
        self._stop(reason)
        if not self.config.retreat_on_abort:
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
            return False
        self.log.append("reached the safe pose")
        return True
