"""`Watchdog`: what the xArm executor checks while it streams, and the first reason it has to stop.

The executor feeds it every joint target it sends (`on_command`), every report packet the SDK receives
(`on_report`, from the SDK's report callback thread) and the joints it reads itself every `poll_every`
targets (the report stream comes at 5 Hz); before each sample it asks `check(now)`. The first rule
that fails is returned as a `WatchdogTrip`, and the executor stops the arm (SDK stop, then motors off). Rules:

    controller_error   a report carries a controller error code (the controller has already stopped)
    report_stalled     no report packet for longer than `report_timeout_s` (a frozen controller, a loose
                       report cable, an SDK thread that died): we no longer know where the arm is
    tracking           a reported joint is more than `max_tracking_error_rad` outside the range of angles it
                       was commanded over in the last `tracking_window_s` before the report arrived (the
                       targets sent in that window and the last one before it). The window absorbs the servo
                       lag and the report's age, so a healthy arm passes, and a stuck, pushed or lagging
                       joint fails within about one window of leaving the commanded path
    tip_clearance      the tool tip, placed by forward kinematics of the reported joints and the head's
                       current pose (`T_base_head`), is deeper than `max_tip_penetration_m` inside the head
                       model's surface (signed distance < -max_tip_penetration_m)
    interrupted        the operator pressed Ctrl-C (`interrupt()`, called from the executor's SIGINT handler)

Times are seconds on the executor's clock (the one that paces the stream); angles rad; distances m.
Thread-safety: `on_report` may run on another thread; one lock guards the report state.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError
from hairbot.head import HeadModel
from hairbot.robot import uf850_constants as uf850

RULES = ("controller_error", "report_stalled", "tracking", "tip_clearance", "interrupted")
"""The watchdog's rules, in the order `check` evaluates them (after `interrupted`, which comes first)."""


@dataclass(kw_only=True)
class WatchdogConfig:
    """Thresholds of the streaming watchdog."""

    max_tracking_error_rad: float = math.radians(2.0)
    """Reported joints may be at most this far (max over joints) from the recently commanded path, rad."""
    tracking_window_s: float = 0.3
    """Targets sent this recently before a report count as where the arm may be (servo lag + report age), s."""
    report_timeout_s: float = 0.5
    """Longest allowed gap between report packets, s (the SDK's default report comes at 5 Hz)."""
    max_tip_penetration_m: float = 0.003
    """The reported tool tip may be at most this deep inside the head model, m."""
    first_report_timeout_s: float = 2.0
    """Before streaming, wait this long for the first report packet (then refuse), s."""
    poll_every: int = 4
    """Also read the joints (`get_servo_angle`) after every this many targets (0: never): the report stream
    comes at 5 Hz, a poll every 4 targets at 100 Hz sees the arm at 25 Hz."""

    def validate(self) -> None:
        """Raise ConfigError unless every threshold is in its range."""
        checks = (
            ("max_tracking_error_rad", self.max_tracking_error_rad, 1e-4, 0.5),
            ("tracking_window_s", self.tracking_window_s, 0.01, 5.0),
            ("report_timeout_s", self.report_timeout_s, 0.01, 5.0),
            ("max_tip_penetration_m", self.max_tip_penetration_m, 0.0, 0.05),
            ("first_report_timeout_s", self.first_report_timeout_s, 0.01, 30.0),
            ("poll_every", self.poll_every, 0, 1000),
        )
        for name, value, low, high in checks:
            if not (math.isfinite(value) and low <= value <= high):
                raise ConfigError(f"WatchdogConfig.{name}: expected in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class WatchdogTrip:
    """Why the watchdog stops the arm: the rule, its value against the limit, and where."""

    rule: str
    value: float
    limit: float
    unit: str
    detail: str

    @property
    def reason(self) -> str:
        """One line for the operator."""
        return f"watchdog: {self.rule} {self.value:.4g} {self.unit} (limit {self.limit:.4g} {self.unit}): {self.detail}"

    def to_json(self) -> dict:
        """The trip as plain JSON types."""
        return {"rule": self.rule, "value": float(self.value), "limit": float(self.limit), "unit": self.unit,
                "detail": self.detail}  # fmt: skip


@dataclass
class Report:
    """What the arm said: arrival time s, joints rad [6], error and warning codes, state; source "report" (a
    report packet from the SDK's stream) or "poll" (a `get_servo_angle` answer the executor asked for)."""

    time: float
    q: np.ndarray
    error_code: int = 0
    warn_code: int = 0
    state: int = 0
    source: str = "report"


@dataclass
class WatchdogStats:
    """Worst values seen while streaming (for the run log and the result)."""

    max_tracking_error_rad: float = 0.0
    max_report_gap_s: float = 0.0
    min_tip_clearance_m: float = math.inf
    reports: int = 0
    evaluations: list = field(default_factory=list)  # [(time s, tracking rad, tip clearance m)] per report


class Watchdog:
    """Checks the stream against the reports (see the module docstring).

    q_start [6] rad: where the arm is before the first target (the trajectory's first sample).
    T_base_head [4, 4]: the head frame in the arm base frame (the registered head pose); T_flange_tip [4, 4].
    """

    def __init__(
        self,
        config: WatchdogConfig,
        q_start: np.ndarray,
        head: HeadModel,
        T_base_head: np.ndarray,
        T_flange_tip: np.ndarray,
        num_samples: int,
    ):
        config.validate()
        self.config = config
        self.head = head
        self.T_head_base = np.linalg.inv(np.asarray(T_base_head, dtype=np.float64))
        self.T_flange_tip = np.asarray(T_flange_tip, dtype=np.float64)
        self._q_start = np.asarray(q_start, dtype=np.float64).copy()
        self._sent_t = np.full(num_samples, np.inf)  # [T] s, send time of each target
        self._sent_q = np.zeros((num_samples, uf850.NUM_JOINTS))  # [T, 6] rad
        self._sent = 0
        self._lock = threading.Lock()
        self._last: Report | None = None  # the latest report or poll
        self._last_packet: Report | None = None  # the latest report packet (the stall rule)
        self._checked: Report | None = None  # the last report the tracking rule looked at
        self._interrupted = False
        self._stream_started: float | None = None
        self.stats = WatchdogStats()

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_command(self, k: int, t: float, q: np.ndarray) -> None:
        """Target `k` (q [6] rad) was sent at time t."""
        if self._stream_started is None:
            self._stream_started = t
        self._sent_t[k] = t
        self._sent_q[k] = q
        self._sent = max(self._sent, k + 1)

    def on_report(self, report: Report) -> None:
        """A report packet or a poll arrived (any thread)."""
        with self._lock:
            if report.source == "report":
                if self._last_packet is not None:
                    gap = report.time - self._last_packet.time
                    self.stats.max_report_gap_s = max(self.stats.max_report_gap_s, gap)
                self._last_packet = report
                self.stats.reports += 1
            if self._last is None or report.time >= self._last.time:
                self._last = report

    def interrupt(self) -> None:
        """The operator asked to stop (Ctrl-C)."""
        self._interrupted = True

    @property
    def last_report(self) -> Report | None:
        """The latest report packet or poll, or None before the first."""
        with self._lock:
            return self._last

    # -- rules -------------------------------------------------------------------------------------------------
    def check(self, now: float) -> WatchdogTrip | None:
        """Evaluate every rule at time `now` -> the first failure, or None."""
        cfg = self.config
        if self._interrupted:
            return WatchdogTrip("interrupted", 1.0, 0.0, "", "the operator pressed Ctrl-C")
        with self._lock:
            report, packet = self._last, self._last_packet
        if packet is None:
            return WatchdogTrip("report_stalled", math.inf, cfg.report_timeout_s, "s", "no report packet yet")
        error_code = packet.error_code or report.error_code
        if error_code:
            return WatchdogTrip(
                "controller_error", error_code, 0, "", f"the report carries controller error C{error_code}"
            )
        since = self._stream_started if self._stream_started is not None else packet.time
        age = now - max(packet.time, since)
        self.stats.max_report_gap_s = max(self.stats.max_report_gap_s, age)
        if age > cfg.report_timeout_s:
            return WatchdogTrip(
                "report_stalled", age, cfg.report_timeout_s, "s", f"no report packet for {age * 1000:.0f} ms"
            )
        if report is self._checked:
            return None
        self._checked = report
        error, j = self.tracking_error(report)
        clearance = self.tip_clearance(report.q)
        self.stats.max_tracking_error_rad = max(self.stats.max_tracking_error_rad, error)
        self.stats.min_tip_clearance_m = min(self.stats.min_tip_clearance_m, clearance)
        self.stats.evaluations.append((report.time, error, clearance))
        if error > cfg.max_tracking_error_rad:
            return WatchdogTrip(
                "tracking",
                error,
                cfg.max_tracking_error_rad,
                "rad",
                f"{uf850.JOINT_NAMES[j]} reported {math.degrees(error):.2f} deg outside the range it was commanded "
                f"over in the last {cfg.tracking_window_s:g} s",
            )
        if clearance < -cfg.max_tip_penetration_m:
            return WatchdogTrip(
                "tip_clearance",
                clearance,
                -cfg.max_tip_penetration_m,
                "m",
                f"the reported tool tip is {-clearance * 1000:.1f} mm inside the head model",
            )
        return None

    def tracking_error(self, report: Report) -> tuple[float, int]:
        """How far the reported joints are outside the range each joint was commanded over in the window before
        the report arrived (the targets sent in it, the last one before it, or the start configuration) ->
        (distance, max over joints, rad; that joint's index)."""
        n = self._sent
        times = self._sent_t[:n]
        lo = int(np.searchsorted(times, report.time - self.config.tracking_window_s, side="left"))
        hi = int(np.searchsorted(times, report.time, side="right"))
        window = self._sent_q[max(lo - 1, 0) : hi]  # [W, 6] rad
        if lo == 0:
            window = np.vstack([self._q_start[None], window])
        below = window.min(axis=0) - report.q  # [6] rad, > 0: below the commanded range
        above = report.q - window.max(axis=0)
        outside = np.maximum(np.maximum(below, above), 0.0)
        j = int(np.argmax(outside))
        return float(outside[j]), j

    def tip_clearance(self, q: np.ndarray) -> float:
        """Signed distance of the tool tip (FK of q [6] rad) to the head model surface, m (< 0: inside)."""
        return float(tip_clearances(q[None], self.head, np.linalg.inv(self.T_head_base), self.T_flange_tip)[0])

    def write_evaluations(self, write) -> None:
        """One `watchdog` check line per evaluated report (`write(kind, **fields)`: the run log's writer)."""
        for time_s, error, clearance in self.stats.evaluations:
            write(
                "check",
                rule="watchdog",
                passed=True,
                value=error,
                limit=self.config.max_tracking_error_rad,
                unit="rad",
                detail="tracking error at a report",
                report_time=time_s,
                tip_clearance_m=clearance,
            )

    def summary(self) -> str:
        """One line: reports seen, worst tracking error, longest report gap, closest tool tip."""
        st = self.stats
        return (
            f"watchdog: {st.reports} reports, max tracking error {math.degrees(st.max_tracking_error_rad):.2f} deg, "
            f"max report gap {st.max_report_gap_s * 1000:.0f} ms, "
            f"min tip clearance {st.min_tip_clearance_m * 1000:.1f} mm"
        )


def tip_clearances(q: np.ndarray, head: HeadModel, T_base_head: np.ndarray, T_flange_tip: np.ndarray) -> np.ndarray:
    """Signed distance of the tool tip to the head model at T_base_head for joint samples q [T, 6] rad -> [T] m
    (< 0: inside). The executor runs it on the whole trajectory against the re-measured head before moving."""
    T = np.linalg.inv(T_base_head) @ uf850.dh_flange_pose(np.asarray(q, dtype=np.float64)) @ T_flange_tip
    return head.sdf(T[..., :3, 3])
