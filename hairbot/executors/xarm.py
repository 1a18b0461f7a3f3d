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

Units: the SDK's default unit follows `XArmAPI(is_radian=False)` (degrees). We never rely on it: every call
that takes or returns angles passes `is_radian` explicitly (targets are converted rad -> deg with numpy, and
the measured angles are requested in radians).
"""

from __future__ import annotations

import math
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


def _default_sdk_factory(ip: str) -> Any:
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
            raise _Abort(f"{name} returned code {code}")
        return result

    def connect(self) -> None:
        """Connect the SDK object if it is not connected yet (then this executor also disconnects it)."""
        sdk = self.sdk
        if not getattr(sdk, "connected", False):
            sdk.connect()
            self.log.append("connect")
            if not getattr(sdk, "connected", False):
                raise ExecutionError(f"xarm: could not connect to {self.config.ip or 'the controller'}")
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
        self._check_controller(where)

    def _call_quiet(self, name: str, *args, sample: int, **kwargs) -> None:
        """Like _call for the per-sample stream (logs only failures, to keep the log short)."""
        code = getattr(self.sdk, name)(*args, **kwargs)
        if code != 0:
            self.log.append(f"{name} -> {code} at sample {sample}")
            raise _Abort(f"{name} returned code {code} at sample {sample}")

    def _check_controller(self, where: str) -> None:
        error = getattr(self.sdk, "error_code", 0)
        if error:
            self.log.append(f"error_code {error} {where}")
            raise _Abort(f"controller error_code {error} {where}")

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
