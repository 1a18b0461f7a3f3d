"""The watchdog, the controller limits and the stream's limits, against the simulated controller through the real
xarm-python-sdk (each fault injected mid-stroke), plus the rules on hand-made reports (no network)."""

from __future__ import annotations

import _thread
import math
import time

import numpy as np
import pytest

from hairbot.executors import XArmConfig, XArmExecutor
from hairbot.executors.controller_limits import ControllerLimitsConfig
from hairbot.executors.runlog import RunLog, read_run_log
from hairbot.executors.watchdog import Report, Watchdog, WatchdogConfig
from hairbot.head import default_head
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.controller_sim.controller import ERROR_COLLISION, STATE_STOPPED
from hairbot.robot.model import default_robot
from tests.executors.test_controller_sim import TIME_SCALE, checked, sim_server  # noqa: F401  (fixtures)

pytestmark = pytest.mark.filterwarnings("ignore:The 'warn' method is deprecated:DeprecationWarning")  # the SDK's


def executor(scale: float = TIME_SCALE, **kwargs) -> XArmExecutor:
    """The real SDK; the trajectory clock runs `scale` x faster, and the joints are read every 4 * scale targets
    (the same number of reads per wall-clock second; see test_controller_sim.scaled_executor)."""
    config = {"ip": "127.0.0.1", "settle_s": 0.05, "max_lateness_s": 1.0, **kwargs.pop("config", {})}
    config.setdefault("watchdog", WatchdogConfig(poll_every=int(4 * scale)))
    if scale > 1:  # no catch-up limit when sped up (see test_controller_sim.scaled_executor)
        config.setdefault("min_send_interval_fraction", 0.0)
    return XArmExecutor(
        XArmConfig(**config),
        clock=lambda: time.perf_counter() * scale,
        sleep=lambda dt: time.sleep(dt / scale),
        **kwargs,
    )


def assert_stopped_and_disabled(controller) -> None:
    held = controller.q.copy()
    time.sleep(0.05)
    controller.advance()
    assert controller.state == STATE_STOPPED and not controller.enabled  # stop, then motors off
    assert np.abs(controller.q - held).max() < 1e-9 and controller.events.errors == []


def test_a_stuck_joint_trips_tracking_and_the_arm_is_stopped_and_disabled(sim_server, checked):  # noqa: F811
    controller = sim_server.controller
    controller.after_servo_commands(20, lambda: controller.stick_joint(0))  # joint1 jams during the approach
    result = executor().execute(checked)
    trip = result.data["watchdog_trip"]
    assert not result.completed and trip.rule == "tracking", result.aborted_reason
    assert "joint1" in result.aborted_reason and result.recovered_to_safe_pose is None  # never moved on its own
    assert 20 < result.samples_sent < 181  # within the approach segment
    assert result.log[-2:] == ["set_state(4) -> 0", "motion_enable(enable=False) -> 0"]
    assert_stopped_and_disabled(controller)


def test_a_stalled_report_stream_trips(sim_server, checked):  # noqa: F811
    controller = sim_server.controller
    controller.after_servo_commands(30, controller.pause_reports)
    result = executor(config={"watchdog": WatchdogConfig(report_timeout_s=0.4, poll_every=16)}).execute(checked)
    assert not result.completed and result.data["watchdog_trip"].rule == "report_stalled", result.aborted_reason
    assert "no report packet for" in result.aborted_reason
    assert 30 <= result.samples_sent < 30 + 0.4 * 100 + 60  # within the timeout (+ the report period)
    assert_stopped_and_disabled(controller)


def test_the_tool_tip_inside_the_head_trips(sim_server, checked):  # noqa: F811
    """Mid-stroke the shoulder (joint2) jams: the wrist moves on, and the tool tip goes into the scalp before the
    joint is far enough off its commanded range for the tracking rule."""
    controller = sim_server.controller
    stroke = checked.segment("stroke")
    controller.after_servo_commands(stroke.start + 60, lambda: controller.stick_joint(1))
    result = executor(scale=2.0).execute(checked)  # 2x: 400 targets at 4x can fall behind on a shared host
    trip = result.data["watchdog_trip"]
    assert not result.completed and trip.rule == "tip_clearance", result.aborted_reason
    assert trip.value < -0.003 and stroke.start + 60 < result.samples_sent < stroke.stop
    assert "mm inside the head model" in result.aborted_reason
    assert_stopped_and_disabled(controller)


def test_ctrl_c_mid_stroke_stops_disables_and_re_raises(sim_server, checked, tmp_path):  # noqa: F811
    controller = sim_server.controller
    controller.after_servo_commands(40, _thread.interrupt_main)  # SIGINT to the main thread, as Ctrl-C sends
    log = RunLog(tmp_path / "run.jsonl")
    with pytest.raises(KeyboardInterrupt):
        executor(run_log=log).execute(checked)
    log.close()
    assert_stopped_and_disabled(controller)
    assert 40 <= len(controller.events.servo_targets) < 45  # stopped within a few samples
    record = read_run_log(tmp_path / "run.jsonl")
    assert "Ctrl-C" in record.stop_reason and record.stop["trip"]["rule"] == "interrupted"


def test_a_controller_error_mid_stroke_is_reported_by_the_watchdog_or_the_stream(sim_server, checked):  # noqa: F811
    controller = sim_server.controller
    controller.after_servo_commands(25, lambda: controller.inject_error(ERROR_COLLISION))
    result = executor(config={"retreat_on_abort": False}).execute(checked)
    assert not result.completed and "C31" in result.aborted_reason and 24 <= result.samples_sent <= 26
    assert controller.state == STATE_STOPPED and not controller.enabled  # stopped, then motors off


def test_controller_limits_are_set_read_back_and_a_mismatch_refuses(sim_server, checked):  # noqa: F811
    controller = sim_server.controller
    ex = executor(config={"limits": ControllerLimitsConfig(collision_sensitivity=2)})
    ex.connect()
    ex.sdk.set_reduced_mode = lambda on: 0  # the call "succeeds" but never reaches the controller
    result = ex.execute(checked)
    ex.disconnect()
    assert not result.completed and result.samples_sent == 0
    assert "controller limit reduced_mode: set True, read back False" in result.aborted_reason
    assert controller.events.servo_targets == [] and not controller.enabled  # refused before the motors are on

    slow = executor(config={"limits": ControllerLimitsConfig(reduced_tcp_speed_mm_s=100.0)}).execute(checked)
    assert not slow.completed and "exceeds the controller's reduced TCP speed cap 100" in slow.aborted_reason
    assert controller.events.servo_targets == []

    limits = ControllerLimitsConfig(collision_sensitivity=4, reduced_tcp_speed_mm_s=220.0, reduced_joint_speed_deg_s=60)
    controller.after_servo_commands(3, controller.press_emergency_stop)  # the limits are set before the first target
    result = executor(config={"limits": limits}).execute(checked)
    assert result.samples_sent == 2, result.aborted_reason
    stored = controller.limits
    assert stored.collision_sensitivity == 4 and stored.reduced_mode is True
    assert stored.reduced_tcp_speed_mm_s == pytest.approx(220.0)
    assert stored.reduced_joint_speed_rad_s == pytest.approx(math.radians(60), rel=1e-6)
    assert any(
        line.startswith("controller limits verified") and "collision_sensitivity=4" in line for line in result.log
    )


def test_the_streamed_targets_never_exceed_the_checked_limits(sim_server, checked, tmp_path):  # noqa: F811
    log = RunLog(tmp_path / "run.jsonl")
    result = executor(scale=1.0, run_log=log).execute(checked)  # the whole stroke, in real time (a shared host
    # cannot stream faster than real time for 8 s without falling behind)
    log.close()
    assert result.completed, result.aborted_reason
    received = np.array([q for _, q in sim_server.controller.events.servo_targets])  # float32 on the wire
    np.testing.assert_array_equal(received, checked.q.astype(np.float32).astype(np.float64))  # all, in order
    dt = 1.0 / checked.trajectory.rate_hz
    quantum = np.abs(received - checked.q).max()  # float32 rounding of each sample, rad
    limits = {c.rule: c for c in checked.report.checks}
    for order, rule in ((1, "joint_velocity"), (2, "joint_acceleration"), (3, "joint_jerk")):
        sent = np.abs(np.diff(received, n=order, axis=0)).max() / dt**order
        planned = np.abs(np.diff(checked.q, n=order, axis=0)).max() / dt**order
        rounding = 2**order * quantum / dt**order  # |finite difference of the rounding| bound
        assert sent <= planned + rounding and planned <= limits[rule].limit, rule
    assert (np.abs(received) <= np.maximum(np.abs(uf850.JOINT_LOWER), uf850.JOINT_UPPER) + 1e-6).all()
    assert (received >= uf850.JOINT_LOWER - 1e-6).all() and (received <= uf850.JOINT_UPPER + 1e-6).all()
    # The run log has every target, the reports and the checks, and the watchdog saw a healthy stream.
    record = read_run_log(tmp_path / "run.jsonl")
    np.testing.assert_allclose(record.command_q, checked.q, atol=1e-12)
    assert record.stop_reason == "completed" and len(record.state_t) > 10
    rules = {c["rule"] for c in record.checks}
    assert {"controller_limits", "start_offset", "watchdog"} <= rules
    worst = max(c["value"] for c in record.checks if c["rule"] == "watchdog")
    assert worst < WatchdogConfig().max_tracking_error_rad


# -- the rules on hand-made reports -------------------------------------------------------------------------------
def _watchdog(checked, n=181, **config):  # noqa: F811
    robot = default_robot()
    wd = Watchdog(WatchdogConfig(**config), checked.q[0], default_head(), robot.T_base_head, robot.T_flange_tip, n)
    for k in range(n):
        wd.on_command(k, 0.01 * k, checked.q[k])
    return wd


def test_watchdog_rules_on_hand_made_reports(checked):  # noqa: F811
    wd = _watchdog(checked)  # the approach, sent at 100 Hz from t = 0
    assert wd.check(1.0).rule == "report_stalled"  # nothing reported yet
    wd.on_report(Report(0.995, checked.q[95].copy()))  # 5 samples of lag: inside the 0.3 s window
    assert wd.check(1.0) is None
    lagging = Report(1.005, checked.q[60].copy())  # 0.4 s behind: joint1 left the window's range
    wd.on_report(lagging)
    error, joint = wd.tracking_error(lagging)
    window = checked.q[70:101]  # sent in (0.705, 1.005] and the one before
    expected = np.maximum(window.min(0) - checked.q[60], checked.q[60] - window.max(0)).max()
    assert error == pytest.approx(expected) and error > wd.config.max_tracking_error_rad
    assert wd.check(1.01).rule == "tracking"
    wd.on_report(Report(1.015, checked.q[100].copy(), error_code=31))
    assert wd.check(1.02).rule == "controller_error"
    wd.on_report(Report(1.025, checked.q[101].copy()))
    assert wd.check(1.03) is None and wd.check(1.6).rule == "report_stalled"
    assert wd.tip_clearance(checked.q[0]) > 0.05  # the start pose is well clear of the head
    wd.interrupt()
    assert wd.check(1.03).rule == "interrupted"
