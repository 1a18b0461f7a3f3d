"""`SimulatedController`: the state machine and joint-space model of a UFactory 850 controller.

It answers the commands that `protocol.Reg` lists, the way xarm-python-sdk expects the real controller to, and
supplies the report packets. Everything is in joint space (no dynamics, no collision geometry):

- Joints follow their reference with a first-order lag, tau = `ControllerConfig.lag_tau_s` (20 ms by default):
  q <- q + (q_ref - q) (1 - exp(-dt / tau)), integrated at the controller's 250 Hz cycle. 20 ms is our
  assumption for a servo loop that tracks a 100 Hz target stream with one or two samples of delay; replace it
  with a measured step response once the real arm is on the bench.
- Servo mode (mode 1): each MOVE_SERVOJ target becomes the reference at once. Position mode (mode 0): MOVE_JOINT
  moves are queued (`cmd_num`) and each is planned as a joint-synchronous trapezoid (the command's speed and
  acceleration), whose position is the reference.
- Mode changes take effect at the next `set_state(0)`, as on the real controller. Reported state: 1 moving,
  2 ready and idle, 3 paused, 4 stopped. Motion commands need the motors enabled, state 0 requested, no error
  and the right mode; otherwise they are refused (status NOT_READY or INVALID) and nothing moves.
- Joint limits are those of `hairbot.robot.uf850_constants` (= the SDK's XARM6_X12 table). A target beyond them
  raises controller error C23 ("Joints Angle Exceed Limit"); a servo target more than `servo_max_step_rad`
  from where the arm is raises C24 ("Speed Exceeds Limit"). Any error stops the arm (state 4) and refuses
  `set_state(0)` until `clean_error`; then `motion_enable` + `set_state(0)` make it ready again. The emergency
  stop button (`press_emergency_stop`) turns the motors off and refuses `motion_enable` until it is released.
- `set_state(4)` stops the arm where it is (the reference is frozen; no deceleration ramp is modelled); the
  loss of the command connection does the same (`on_disconnect`).

Safety settings the executor sets before motion and reads back (`ControllerLimits`): collision sensitivity
(SET_COLLIS_SENS, answered in every report packet), reduced mode on/off (SET_REDUCED_MODE / GET_REDUCED_MODE)
and its TCP and joint speed caps (SET_REDUCED_TRSV / SET_REDUCED_P2PV), all answered by GET_REDUCED_STATE.
They are stored and answered, not enforced (no collision model, no Cartesian speed supervision).

Test hooks (faults): `inject_error`, `inject_warning`, `press_emergency_stop` / `release_emergency_stop`,
`stick_joint` (a joint stops following its reference: a jammed joint, or one held by an obstacle),
`pause_reports` / `resume_reports` (the report stream stalls while the connections stay open), and
`after_servo_commands(n, action)` to do any of these (or drop the connection: the server's `drop_clients`)
when the n-th servo target arrives, i.e. mid-stroke. Thread-safe: one lock around all state.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hairbot.errors import ConfigError
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.controller_sim.protocol import Reg, ReportFields, Request, Status, floats, parse_floats

ERROR_JOINT_LIMIT = 23
"""Controller error "Joints Angle Exceed Limit". [SDK] x_code.ControllerErrorCodeMap"""
ERROR_SPEED_LIMIT = 24
"""Controller error "Speed Exceeds Limit". [SDK] x_code.ControllerErrorCodeMap"""
ERROR_COLLISION = 31
"""Controller error "Collision Caused Abnormal Current". [SDK] x_code.ControllerErrorCodeMap"""
COLLISION_SENSITIVITY_RANGE = range(0, 6)
"""Collision sensitivity 0 (detection off) .. 5 (most sensitive). [SDK] XArmAPI.set_collision_sensitivity"""
ROBOT_TYPE_850 = 12
"""The 850's robot type (XARM6_X12), as the report and the version string give it. [SDK] XCONF.Robot.Type"""

STATE_MOVING, STATE_READY, STATE_PAUSED, STATE_STOPPED = 1, 2, 3, 4
"""Reported states. [SDK] XArmAPI.state docstring"""
MODE_POSITION, MODE_SERVO = 0, 1


@dataclass(kw_only=True)
class ControllerConfig:
    """The simulated controller's model parameters."""

    lag_tau_s: float = 0.02
    """Time constant of the first-order lag by which the joints follow their reference, s (our assumption)."""
    cycle_s: float = 0.004
    """Integration step: the controller's 250 Hz servo cycle, s."""
    report_period_s: float = 0.2
    """Report packet period, s: 5 Hz; the SDK counts report gaps over 205 ms as late (comm/base.py)."""
    servo_max_step_rad: float = math.radians(18.0)
    """A servo target farther than this from the arm raises C24 (180 deg/s for 0.1 s)."""
    limit_tolerance_rad: float = 1e-4
    """Slack on the joint limits (float32 on the wire rounds 2 pi up by 2e-7)."""
    q0_rad: tuple[float, ...] = tuple(uf850.HOME_Q)
    """Joint angles at start-up, rad [6]."""
    firmware: str = "v2.6.0"
    """Firmware version reported by GET_VERSION (>= 2.0.102: the SDK waits on motion feedback)."""
    robot_sn: str = "FX8506SIM0001"
    """Robot serial number (the SDK reads chars 2:6 as the hardware series; >= 8500 keeps the 850's limits)."""
    control_box_sn: str = "AC1300SIM01"
    """Control box serial number."""

    @property
    def version_string(self) -> str:
        """GET_VERSION's answer: "axis,type,robot sn,control box sn,firmware" (the SDK parses it with a regex)."""
        return f"{uf850.NUM_JOINTS},{ROBOT_TYPE_850},{self.robot_sn},{self.control_box_sn},{self.firmware}"

    def validate(self) -> None:
        if not (0 < self.lag_tau_s <= 1):
            raise ConfigError(f"ControllerConfig.lag_tau_s: expected in (0, 1] s, got {self.lag_tau_s}")
        if not (0 < self.cycle_s <= 0.02):
            raise ConfigError(f"ControllerConfig.cycle_s: expected in (0, 0.02] s, got {self.cycle_s}")
        if not (0.001 <= self.report_period_s <= 0.2):
            raise ConfigError(
                f"ControllerConfig.report_period_s: expected in [0.001, 0.2] s, got {self.report_period_s}"
            )
        if len(self.version_string) > 39:
            raise ConfigError(
                f"ControllerConfig: expected a version string of at most 39 characters, got {self.version_string!r}"
            )
        q0 = np.asarray(self.q0_rad, float)
        if q0.shape != (6,) or (q0 < uf850.JOINT_LOWER).any() or (q0 > uf850.JOINT_UPPER).any():
            raise ConfigError(
                f"ControllerConfig.q0_rad: expected 6 angles inside the joint limits, got {self.q0_rad!r}"
            )


@dataclass
class ControllerLimits:
    """The controller's own safety settings (what the SDK's setters store and its getters answer)."""

    collision_sensitivity: int = 3
    """0 (collision detection off) .. 5 (most sensitive)."""
    reduced_mode: bool = False
    """Reduced mode on: the reduced speed caps apply."""
    reduced_tcp_speed_mm_s: float = 250.0
    """TCP speed cap in reduced mode, mm/s."""
    reduced_joint_speed_rad_s: float = math.pi
    """Joint speed cap in reduced mode, rad/s."""


@dataclass
class _Move:
    """A queued controller-planned joint move (MOVE_JOINT)."""

    target: np.ndarray  # [6] rad
    speed: float  # rad/s
    acc: float  # rad/s^2
    on_finish: Callable[[int], None] | None  # feedback: called with 0 (done) or 2 (discarded)
    start: np.ndarray | None = None  # [6] rad, set when it starts
    t0: float = 0.0
    duration: float = 0.0


@dataclass
class _Trigger:
    count: int
    action: Callable[[], None]
    done: bool = False


@dataclass
class ControllerEvents:
    """What the controller did, for tests: servo targets received and the errors raised."""

    servo_targets: list = field(default_factory=list)  # [(time s, [6] rad)]
    errors: list = field(default_factory=list)  # [(time s, code)]


class SimulatedController:
    """The UFactory 850 controller's state machine and joint model (see the module docstring)."""

    def __init__(self, config: ControllerConfig | None = None, clock: Callable[[], float] = time.monotonic):
        self.config = config or ControllerConfig()
        self.config.validate()
        self._clock = clock
        self._lock = threading.RLock()
        self.q = np.array(self.config.q0_rad, dtype=float)  # [6] rad, measured
        self.q_ref = self.q.copy()  # [6] rad, what the servo loop tracks
        self.mode = MODE_POSITION
        self._pending_mode = MODE_POSITION
        self.enabled = False
        self._requested_state = STATE_STOPPED  # 0 (go), 3 (pause) or 4 (stop)
        self.error_code = 0
        self.warn_code = 0
        self._estop_pressed = False
        self._moves: list[_Move] = []
        self._servo_count = 0
        self._triggers: list[_Trigger] = []
        self._t = self._clock()
        self.events = ControllerEvents()
        self.limits = ControllerLimits()
        self._stuck: dict[int, float] = {}  # joint index -> the angle it is stuck at, rad
        self.reports_paused = False

    # -- model -------------------------------------------------------------------------------------------------
    def advance(self) -> None:
        """Integrate the joints up to now, in whole controller cycles."""
        with self._lock:
            now = self._clock()
            dt = self.config.cycle_s
            alpha = 1.0 - math.exp(-dt / self.config.lag_tau_s)
            cycles = int((now - self._t) / dt + 1e-9)  # whole cycles (the epsilon: float rounding of now)
            t0 = self._t
            if not self._moves and np.abs(self.q_ref - self.q).max() < 1e-12:
                cycles_to_run = 0  # at rest: nothing to integrate
            else:
                cycles_to_run = cycles
            for k in range(1, cycles_to_run + 1):
                self._plan_reference(t0 + k * dt, dt)
                self.q += (self.q_ref - self.q) * alpha
                for joint, angle in self._stuck.items():
                    self.q[joint] = angle
            self._t = t0 + cycles * dt

    def _plan_reference(self, t: float, dt: float) -> None:
        if not self._moves:
            return
        move = self._moves[0]
        if not self._can_move():  # paused: the move's clock waits too
            move.t0 += dt
            return
        if move.start is None:
            move.start, move.t0 = self.q_ref.copy(), t
        distance = float(np.abs(move.target - move.start).max())  # the slowest joint sets the pace
        s, move.duration = _trapezoid_fraction(t - move.t0, distance, move.speed, move.acc)
        self.q_ref = move.start + s * (move.target - move.start)
        if s >= 1.0 and np.abs(self.q - move.target).max() < 1e-4:
            self._moves.pop(0)
            if move.on_finish is not None:
                move.on_finish(0)

    def _can_move(self) -> bool:
        return self.enabled and self._requested_state == 0 and self.error_code == 0

    @property
    def state(self) -> int:
        """The reported state: 1 moving, 2 ready, 3 paused, 4 stopped."""
        with self._lock:
            if not self._can_move():
                return STATE_PAUSED if self._requested_state == STATE_PAUSED and self.enabled else STATE_STOPPED
            moving = bool(self._moves) or np.abs(self.q_ref - self.q).max() > 1e-5
            return STATE_MOVING if moving else STATE_READY

    def _stop(self) -> None:
        """Stop where the arm is: freeze the reference, discard queued moves."""
        self._requested_state = STATE_STOPPED
        self.q_ref = self.q.copy()
        self._discard_moves()

    def _discard_moves(self) -> None:
        moves, self._moves = self._moves, []
        for move in moves:
            if move.on_finish is not None:
                move.on_finish(2)  # feedback code 2: discarded

    def _raise_error(self, code: int) -> None:
        self.error_code = code
        self.events.errors.append((self._clock(), code))
        self._stop()

    def status_byte(self, invalid: bool = False) -> int:
        """The status byte of a response now (protocol.Status bits)."""
        status = Status.INVALID if invalid else 0
        if self.error_code:
            status |= Status.ERROR
        if self.warn_code:
            status |= Status.WARN
        if not self._can_move():
            status |= Status.NOT_READY
        return status

    # -- test hooks --------------------------------------------------------------------------------------------
    def inject_error(self, code: int) -> None:
        """The controller detects error `code` now (e.g. 31, a collision): it stops the arm."""
        with self._lock:
            self.advance()
            self._raise_error(int(code))

    def inject_warning(self, code: int) -> None:
        """The controller raises warning `code` (e.g. 11, its command cache is full); nothing stops."""
        with self._lock:
            self.warn_code = int(code)

    def press_emergency_stop(self) -> None:
        """The emergency stop button: motors off, the arm stops; nothing re-enables it until it is released."""
        with self._lock:
            self.advance()
            self._estop_pressed = True
            self.enabled = False
            self._stop()

    def release_emergency_stop(self) -> None:
        """Release the button: `motion_enable` works again (the arm stays stopped until enabled and set ready)."""
        with self._lock:
            self._estop_pressed = False

    def stick_joint(self, joint: int) -> None:
        """Joint `joint` (0-based) stops where it is: its reference moves on, its measured angle does not."""
        with self._lock:
            self.advance()
            if not 0 <= joint < uf850.NUM_JOINTS:
                raise ConfigError(f"stick_joint: expected a joint index 0..5, got {joint}")
            self._stuck[int(joint)] = float(self.q[joint])

    def pause_reports(self) -> None:
        """The report stream stalls: report connections stay open but no packet is sent."""
        self.reports_paused = True

    def resume_reports(self) -> None:
        """Report packets flow again."""
        self.reports_paused = False

    def when_moves_done(self, callback: Callable[[int], None]) -> bool:
        """Call `callback(code)` when the queued moves finish (FEEDBACK_CHECK) -> False if none is queued."""
        with self._lock:
            if not self._moves:
                return False
            last = self._moves[-1]
            previous = last.on_finish

            def both(code: int) -> None:
                if previous is not None:
                    previous(code)
                callback(code)

            last.on_finish = both
            return True

    def after_servo_commands(self, count: int, action: Callable[[], None]) -> None:
        """Call `action` when the `count`-th servo target (MOVE_SERVOJ) arrives, before it is handled."""
        with self._lock:
            self._triggers.append(_Trigger(int(count), action))

    def on_disconnect(self) -> None:
        """The command connection closed: stop the arm (a lost client must not leave a stream running)."""
        with self._lock:
            self.advance()
            self._stop()

    # -- reports -----------------------------------------------------------------------------------------------
    def report_fields(self) -> ReportFields:
        with self._lock:
            self.advance()
            return ReportFields(
                state=self.state,
                mode=self.mode,
                cmd_num=len(self._moves),
                angles_rad=tuple(self.q) + (0.0,),
                tcp_pose=self._tcp_pose(),
                motors_enabled=self.enabled,
                error_code=self.error_code,
                warn_code=self.warn_code,
                robot_type=ROBOT_TYPE_850,
                axis=uf850.NUM_JOINTS,
                collision_sensitivity=self.limits.collision_sensitivity,
            )

    def _tcp_pose(self) -> tuple[float, ...]:
        """Flange pose in the base frame by the DH chain: x, y, z mm; roll, pitch, yaw rad (R = Rz Ry Rx)."""
        T = uf850.dh_flange_pose(self.q)
        R = T[:3, :3]
        pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
        roll, yaw = math.atan2(R[2, 1], R[2, 2]), math.atan2(R[1, 0], R[0, 0])
        return tuple(T[:3, 3] * 1000.0) + (roll, pitch, yaw)

    # -- commands ----------------------------------------------------------------------------------------------
    def handle(self, request: Request, feedback: Callable[[int], None] | None = None) -> tuple[int, bytes]:
        """Answer one command -> (status byte, payload). `feedback(code)`: called when a motion command whose
        feedback was asked for (SET_FEEDBACK_TYPE) finishes."""
        with self._lock:
            self.advance()
            handler = self._HANDLERS.get(request.register)
            if handler is None:
                return self.status_byte(invalid=True), b""
            return handler(self, request.params, feedback)

    def _get_version(self, params, feedback):
        return self.status_byte(), self.config.version_string.encode("ascii").ljust(40, b"\0")

    def _get_robot_sn(self, params, feedback):
        text = f"{self.config.robot_sn}\0{self.config.control_box_sn}"
        return self.status_byte(), text.encode("ascii").ljust(40, b"\0")

    def _get_state(self, params, feedback):
        return self.status_byte(), bytes([self.state])

    def _get_cmdnum(self, params, feedback):
        return self.status_byte(), struct.pack(">H", len(self._moves))

    def _get_error(self, params, feedback):
        return self.status_byte(), bytes([self.error_code, self.warn_code])

    def _clean_error(self, params, feedback):
        if not self._estop_pressed:
            self.error_code = 0
        return self.status_byte(), b""

    def _clean_warn(self, params, feedback):
        self.warn_code = 0
        return self.status_byte(), b""

    def _motion_enable(self, params, feedback):
        if len(params) < 2:
            return self.status_byte(invalid=True), b""
        if self._estop_pressed:
            return self.status_byte(invalid=True), b""
        self.enabled = bool(params[1])  # params[0]: 8 = all joints (per-joint enabling is not modelled)
        if not self.enabled:
            self._stop()
        return self.status_byte(), b""

    def _set_mode(self, params, feedback):
        if not params or params[0] not in (MODE_POSITION, MODE_SERVO):
            return self.status_byte(invalid=True), b""  # modes 2 (teach), 4-7 (velocity, online): not modelled
        self._pending_mode = params[0]
        return self.status_byte(), b""

    def _set_state(self, params, feedback):
        if not params or params[0] not in (0, STATE_PAUSED, STATE_STOPPED):
            return self.status_byte(invalid=True), b""
        value = params[0]
        if value == STATE_STOPPED:
            self._stop()
        elif value == 0:
            if self.error_code or not self.enabled:
                return self.status_byte(invalid=True), b""  # refused: the arm stays stopped
            if self._pending_mode != self.mode:
                self.mode = self._pending_mode
                self._discard_moves()
            self._requested_state = 0
        else:
            self._requested_state = STATE_PAUSED
        return self.status_byte(), b""

    def _check_limits(self, q: np.ndarray) -> bool:
        tol = self.config.limit_tolerance_rad
        if (q < uf850.JOINT_LOWER - tol).any() or (q > uf850.JOINT_UPPER + tol).any():
            self._raise_error(ERROR_JOINT_LIMIT)
            return False
        return True

    def _move_servoj(self, params, feedback):
        self._servo_count += 1
        for trigger in self._triggers:
            if not trigger.done and self._servo_count >= trigger.count:
                trigger.done = True
                trigger.action()
        target = np.array(parse_floats(params, 7)[: uf850.NUM_JOINTS])
        self.events.servo_targets.append((self._clock(), target))
        if self.mode != MODE_SERVO:
            return self.status_byte(invalid=True), b""
        if not self._can_move():
            return self.status_byte(), b""  # NOT_READY / ERROR in the status: ignored
        if self._check_limits(target):
            if np.abs(target - self.q).max() > self.config.servo_max_step_rad:
                self._raise_error(ERROR_SPEED_LIMIT)
            else:
                self.q_ref = target
        return self.status_byte(), b""

    def _move_joint(self, params, feedback):
        values = parse_floats(params, 10)  # 7 angles rad, speed rad/s, acc rad/s^2, mvtime
        target = np.array(values[: uf850.NUM_JOINTS])
        if self.mode != MODE_POSITION or not (values[7] > 0 and values[8] > 0):
            return self.status_byte(invalid=True), b""
        if not self._can_move():
            return self.status_byte(), b""
        if self._check_limits(target):
            self._moves.append(_Move(target, float(values[7]), float(values[8]), feedback))
        return self.status_byte(), b""

    def _set_collision_sensitivity(self, params, feedback):
        if not params or params[0] not in COLLISION_SENSITIVITY_RANGE:
            return self.status_byte(invalid=True), b""
        self.limits.collision_sensitivity = int(params[0])
        return self.status_byte(), b""

    def _set_reduced_mode(self, params, feedback):
        if not params or params[0] not in (0, 1):
            return self.status_byte(invalid=True), b""
        self.limits.reduced_mode = bool(params[0])
        return self.status_byte(), b""

    def _get_reduced_mode(self, params, feedback):
        return self.status_byte(), bytes([int(self.limits.reduced_mode)])

    def _set_reduced_tcp_speed(self, params, feedback):
        (speed,) = parse_floats(params, 1)
        if not (speed > 0 and math.isfinite(speed)):
            return self.status_byte(invalid=True), b""
        self.limits.reduced_tcp_speed_mm_s = float(speed)
        return self.status_byte(), b""

    def _set_reduced_joint_speed(self, params, feedback):
        (speed,) = parse_floats(params, 1)
        if not (speed > 0 and math.isfinite(speed)):
            return self.status_byte(invalid=True), b""
        self.limits.reduced_joint_speed_rad_s = float(speed)
        return self.status_byte(), b""

    def _get_reduced_state(self, params, feedback):
        """79 bytes: on u8 | TCP boundary 6 x s16 (mm, not modelled: 0) | TCP speed, joint speed 2 x f32 | joint
        ranges 14 x f32 (the joint limits) | fence on u8 | collision rebound u8. [SDK] get_reduced_states"""
        lim = self.limits
        ranges = np.stack([uf850.JOINT_LOWER, uf850.JOINT_UPPER], axis=1).ravel().tolist()
        payload = bytes([int(lim.reduced_mode)]) + bytes(12)
        payload += floats([lim.reduced_tcp_speed_mm_s, lim.reduced_joint_speed_rad_s], 2) + floats(ranges, 14)
        return self.status_byte(), payload + bytes([0, 0])

    def _get_joint_pos(self, params, feedback):
        return self.status_byte(), floats(self.q, 7)

    def _get_tcp_pose(self, params, feedback):
        return self.status_byte(), floats(self._tcp_pose(), 6)

    def _ok(self, params, feedback):
        return self.status_byte(), b""

    _HANDLERS = {
        Reg.GET_VERSION: _get_version,
        Reg.GET_ROBOT_SN: _get_robot_sn,
        Reg.MOTION_EN: _motion_enable,
        Reg.SET_STATE: _set_state,
        Reg.GET_STATE: _get_state,
        Reg.GET_CMDNUM: _get_cmdnum,
        Reg.GET_ERROR: _get_error,
        Reg.CLEAN_ERR: _clean_error,
        Reg.CLEAN_WAR: _clean_warn,
        Reg.SET_MODE: _set_mode,
        Reg.MOVE_JOINT: _move_joint,
        Reg.MOVE_SERVOJ: _move_servoj,
        Reg.GET_TCP_POSE: _get_tcp_pose,
        Reg.GET_JOINT_POS: _get_joint_pos,
        Reg.FEEDBACK_CHECK: _ok,  # the server sends its feedback when the queued moves are done
        Reg.SET_COLLIS_SENS: _set_collision_sensitivity,
        Reg.SET_REDUCED_TRSV: _set_reduced_tcp_speed,
        Reg.SET_REDUCED_P2PV: _set_reduced_joint_speed,
        Reg.GET_REDUCED_MODE: _get_reduced_mode,
        Reg.SET_REDUCED_MODE: _set_reduced_mode,
        Reg.GET_REDUCED_STATE: _get_reduced_state,
        Reg.SET_FEEDBACK_TYPE: _ok,  # the server keeps the type per connection
    }


def _trapezoid_fraction(t: float, distance: float, speed: float, acc: float) -> tuple[float, float]:
    """Rest-to-rest trapezoidal (triangular when short) profile over `distance` with peak `speed` and `acc`:
    -> (fraction of the distance covered at time t, total duration)."""
    if distance <= 0:
        return 1.0, 0.0
    peak = min(speed, math.sqrt(distance * acc))
    ramp = peak / acc
    duration = distance / peak + ramp
    if t >= duration:
        return 1.0, duration
    if t < ramp:
        covered = 0.5 * acc * t * t
    elif t < duration - ramp:
        covered = 0.5 * acc * ramp * ramp + peak * (t - ramp)
    else:
        covered = distance - 0.5 * acc * (duration - t) ** 2
    return covered / distance, duration
