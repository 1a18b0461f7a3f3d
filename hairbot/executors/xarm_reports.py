"""`ReportFeed`: the SDK's report stream as the executor sees it, for the watchdog and the run log.

xarm-python-sdk parses the controller's report packets on its own thread and calls the callbacks registered
with `register_report_callback` (a public API) for each. The feed stamps each packet with the executor's
clock when it arrives, converts the joints from the SDK's default unit (`default_is_radian`) to radians,
writes a `state` line to the run log and hands the packet to the watchdog.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import numpy as np

from hairbot.executors.runlog import RunLog
from hairbot.executors.watchdog import Report, Watchdog
from hairbot.robot import uf850_constants as uf850


class ReportFeedError(Exception):
    """The report stream cannot be used (no callback API, refused, or no packet in time)."""


class ReportFeed:
    """Registers a report callback on `sdk`; `attach` a watchdog to receive every packet from then on."""

    def __init__(self, sdk: Any, clock: Callable[[], float], run_log: RunLog | None = None):
        self.sdk = sdk
        self._clock = clock
        self._run_log = run_log
        self._lock = threading.Lock()
        self._latest: Report | None = None
        self._watchdog: Watchdog | None = None
        self._registered = False

    @property
    def latest(self) -> Report | None:
        """The latest packet, or None."""
        with self._lock:
            return self._latest

    def _on_report(self, data: dict) -> None:
        joints = np.asarray(data.get("joints", ())[: uf850.NUM_JOINTS], dtype=np.float64)
        if joints.shape != (uf850.NUM_JOINTS,):
            return
        if not getattr(self.sdk, "default_is_radian", False):
            joints = np.radians(joints)
        report = Report(
            self._clock(),
            joints,
            int(data.get("error_code") or 0),
            int(data.get("warn_code") or 0),
            int(data.get("state") or 0),
        )
        with self._lock:
            self._latest = report
            watchdog = self._watchdog
        if watchdog is not None:
            watchdog.on_report(report)
        if self._run_log is not None:
            self._run_log.write(
                "state", q=joints, error=report.error_code, warn=report.warn_code, state=report.state, source="report"
            )

    def start(self) -> None:
        """Register the callback (joints, state, error and warning codes). Raises ReportFeedError."""
        register = getattr(self.sdk, "register_report_callback", None)
        if register is None:
            raise ReportFeedError("the SDK object has no register_report_callback: the watchdog cannot see the arm")
        ok = register(
            self._on_report,
            report_cartesian=False,
            report_joints=True,
            report_state=True,
            report_error_code=True,
            report_warn_code=True,
            report_mtable=False,
            report_mtbrake=False,
            report_cmd_num=False,
        )
        if ok is False:
            raise ReportFeedError("the SDK refused the report callback (is its report stream enabled?)")
        self._registered = True

    def attach(self, watchdog: Watchdog | None) -> None:
        """Send every packet to `watchdog` from now on (and the latest one now); None detaches."""
        with self._lock:
            self._watchdog = watchdog
            latest = self._latest
        if watchdog is not None and latest is not None:
            watchdog.on_report(latest)

    def stop(self) -> None:
        """Release the callback (idempotent; whatever the SDK raises)."""
        self.attach(None)
        if self._registered:
            try:
                self.sdk.release_report_callback(self._on_report)
            except Exception:
                pass
            self._registered = False

    def wait_first(self, after: float, timeout_s: float) -> None:
        """Wait up to timeout_s (wall clock) for a packet stamped at or after `after`. Raises ReportFeedError."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            report = self.latest
            if report is not None and report.time >= after:
                return
            time.sleep(0.005)
        raise ReportFeedError(f"no report packet from the controller within {timeout_s:g} s (the watchdog needs them)")
