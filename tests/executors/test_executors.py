"""Executors: the dry run records, the xArm executor drives a fake SDK (no network) and aborts safely."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hairbot.assets import REPO_ROOT
from hairbot.errors import ConfigError, SafetyViolation
from hairbot.executors import (
    DryRunExecutor,
    ExecutionError,
    Executor,
    XArmConfig,
    XArmExecutor,
)
from hairbot.robot.plan import plan_stroke
from hairbot.robot.safety import SafetyReport, make_check
from hairbot.robot.timing import JointTrajectory
from hairbot.stroke import Stroke
from tests.executors.fake_xarm import FakeClock, FakeXArm


@pytest.fixture(scope="module")
def checked():
    return plan_stroke(Stroke.load(REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"))


def make_executor(checked, **fake_kwargs):
    fake = FakeXArm(angles_rad=checked.q[0], **fake_kwargs)
    clock = FakeClock()
    fake.clock = clock
    ex = XArmExecutor(XArmConfig(ip="192.0.2.1"), sdk_factory=lambda ip: fake, clock=clock, sleep=clock.sleep)
    return ex, fake, clock


def test_dry_run_records_trajectory_and_checks(checked):
    ex = DryRunExecutor()
    result = ex.execute(checked)
    assert result.completed and result.samples_sent == 0
    assert ex.history == [checked]
    assert result.duration_s == pytest.approx(checked.trajectory.duration_s)
    assert isinstance(ex, Executor)


def test_xarm_call_sequence_and_units(checked):
    ex, fake, clock = make_executor(checked)
    result = ex.execute(checked)
    assert result.completed, result.aborted_reason
    T = len(checked.t)
    names = fake.names()
    limits = [
        "set_collision_sensitivity",
        "set_reduced_max_tcp_speed",
        "set_reduced_max_joint_speed",
        "set_reduced_mode",
        "get_reduced_states",
    ]
    assert names[:12] == [
        "connect",
        *limits,  # set and read back before the motors are enabled
        "clean_error",
        "clean_warn",
        "motion_enable",
        "set_mode",
        "set_state",
        "get_servo_angle",
    ]
    assert fake.calls[8][2] == {"enable": True}
    assert fake.calls[9][1] == (1,) and fake.calls[10][1] == (0,)  # servo mode, motion state
    assert fake.calls[11][2] == {"is_radian": True}
    servo = [c for c in fake.calls if c[0] == "set_servo_angle_j"]
    assert len(servo) == T == result.samples_sent
    sent = np.array([c[1][0] for c in servo])
    np.testing.assert_allclose(sent, checked.q * 180.0 / math.pi, rtol=0, atol=1e-9)  # radians -> degrees
    assert all(c[2] == {"is_radian": False} for c in servo)
    assert names[-3:] == ["set_mode", "set_state", "disconnect"]
    assert fake.calls[-3][1] == (0,)
    # Streamed at the trajectory's rate: sample k goes out at t0 + t[k].
    times = np.array(fake.servo_times)
    np.testing.assert_allclose(times - times[0], checked.t, atol=1e-9)


def test_xarm_aborts_on_an_error_code_and_goes_to_the_safe_pose(checked):
    ex, fake, _ = make_executor(checked, codes={"set_servo_angle_j": lambda n: 0 if n < 10 else 9})
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 10
    assert "set_servo_angle_j returned code 9 at sample 10" in result.aborted_reason
    names = fake.names()
    assert names.count("set_servo_angle_j") == 11  # the failing call, then no more
    last_servo = len(names) - 1 - names[::-1].index("set_servo_angle_j")
    after = names[last_servo + 1 :]
    assert after == [
        "set_state",
        "clean_error",
        "clean_warn",
        "motion_enable",
        "set_mode",
        "set_state",
        "set_servo_angle",
        "disconnect",
    ]
    stop = fake.calls[last_servo + 1]
    assert stop[1] == (4,)  # stop state first
    move = fake.calls[-2]
    np.testing.assert_allclose(move[2]["angle"], np.degrees(checked.q[0]), atol=1e-9)
    assert move[2]["is_radian"] is False and move[2]["wait"] is True and move[2]["speed"] <= 30
    assert result.recovered_to_safe_pose is True


def test_xarm_aborts_on_a_controller_error_code(checked):
    ex, fake, _ = make_executor(checked, error_after_servo=25)
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 25
    assert "error_code 31" in result.aborted_reason
    # Recovery: clean_error clears it in the fake? No: error_code stays 31, so the move to the safe pose is
    # refused and the arm stays stopped.
    assert "set_servo_angle" not in fake.names()
    assert result.recovered_to_safe_pose is False
    assert fake.names()[-1] == "disconnect"


def test_xarm_failed_recovery_leaves_the_arm_stopped(checked):
    codes = {"set_servo_angle_j": lambda n: 0 if n < 3 else 1, "clean_error": lambda n: 0 if n == 0 else 2}
    ex, fake, _ = make_executor(checked, codes=codes)
    result = ex.execute(checked)
    assert not result.completed and result.recovered_to_safe_pose is False
    assert "set_servo_angle" not in fake.names()
    assert any("recovery failed" in line for line in result.log)


def test_xarm_setup_error_stops_before_moving(checked):
    ex, fake, _ = make_executor(checked, codes={"set_mode": 1})
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 0
    assert "set_mode returned code 1" in result.aborted_reason
    assert "set_servo_angle_j" not in fake.names() and "set_servo_angle" not in fake.names()
    assert ("set_state", (4,), {}) in fake.calls and result.recovered_to_safe_pose is None


def test_xarm_refuses_when_the_arm_is_not_at_the_start(checked):
    ex, fake, _ = make_executor(checked)
    fake.angles_rad = checked.q[0] + np.array([0, 0, 0.05, 0, 0, 0])
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 0
    assert "from the trajectory start" in result.aborted_reason
    # Refused before streaming: it must not "fix" the offset by moving the arm to the start on its own.
    assert "set_servo_angle_j" not in fake.names() and "set_servo_angle" not in fake.names()


def test_executors_refuse_unchecked_or_failed_trajectories(checked):
    fake = FakeXArm(angles_rad=checked.q[0])
    ex = XArmExecutor(sdk=fake)
    failed = dataclasses.replace(
        checked,
        report=SafetyReport(checks=checked.report.checks + [make_check("eye_keepout", 0.01, 0.048, "m", "min", 5)]),
    )
    with pytest.raises(SafetyViolation) as info:
        ex.execute(failed)
    assert info.value.rule == "eye_keepout" and info.value.sample == 5
    tr = checked.trajectory
    writable = JointTrajectory(
        t=tr.t.copy(), q=tr.q.copy(), qd=tr.qd.copy(), qdd=tr.qdd.copy(), rate_hz=tr.rate_hz, segments=tr.segments
    )
    with pytest.raises(ExecutionError, match="read-only"):
        ex.execute(dataclasses.replace(checked, trajectory=writable))
    with pytest.raises(ExecutionError):
        DryRunExecutor().execute(tr)
    assert fake.calls == []  # nothing reached the arm


def test_xarm_config_validation():
    with pytest.raises(ConfigError):
        XArmExecutor(XArmConfig())  # no ip, no sdk
    with pytest.raises(ConfigError):
        XArmConfig(safe_pose_rad=(0, 0, 1.0, 0, 0, 0)).validate()  # joint3 above its limit
    with pytest.raises(ConfigError):
        XArmConfig(safe_speed_deg_s=90).validate()


def test_xarm_sdk_exception_aborts_and_ctrl_c_stops(checked):
    def boom(n):
        if n == 5:
            raise ConnectionError("socket closed")
        return 0

    ex, fake, _ = make_executor(checked, codes={"set_servo_angle_j": boom})
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 5 and "socket closed" in result.aborted_reason
    assert ("set_state", (4,), {}) in fake.calls

    def interrupt(n):
        if n == 3:
            raise KeyboardInterrupt
        return 0

    ex, fake, _ = make_executor(checked, codes={"set_servo_angle_j": interrupt})
    with pytest.raises(KeyboardInterrupt):
        ex.execute(checked)
    names = fake.names()
    last_servo = len(names) - 1 - names[::-1].index("set_servo_angle_j")
    assert names.count("set_servo_angle_j") == 3  # the 4th call raised
    assert names[last_servo + 1 :] == ["set_state", "motion_enable", "disconnect"]  # stopped, motors off
    assert fake.calls[-3][1] == (4,) and fake.calls[-2][2] == {"enable": False}  # no automatic move


def test_xarm_never_bursts_to_catch_up_after_a_stall(checked):
    """A 35 ms stall at sample 50: the next targets go out at least half a period apart until back on schedule."""
    holder = {}

    def stall(n):
        if n == 50:
            holder["clock"].now += 0.035
        return 0

    ex, fake, clock = make_executor(checked, codes={"set_servo_angle_j": stall})
    holder["clock"] = clock
    result = ex.execute(checked)
    assert result.completed, result.aborted_reason
    times = np.array(fake.servo_times)  # sample 50 is recorded after its stall
    gaps = np.diff(times)
    dt = 1.0 / checked.trajectory.rate_hz
    assert gaps.min() >= 0.5 * dt - 1e-12  # never two targets closer than half a period
    assert gaps[49] == pytest.approx(dt + 0.035)
    np.testing.assert_allclose(gaps[50:57], 0.5 * dt, atol=1e-12)  # 35 ms made up 5 ms per sample
    assert gaps[57] == pytest.approx(dt)
    np.testing.assert_allclose(times[-100:] - times[0], checked.t[-100:], atol=1e-9)  # back on schedule


def test_xarm_rechecks_the_head_before_each_stroke_and_refuses_or_replans(checked):
    from hairbot.head import default_head
    from hairbot.robot.head_pose import HeadMonitor
    from hairbot.robot.model import default_robot

    planned = default_robot().T_base_head
    measured = [planned, planned.copy()]
    measured[1][:3, 3] += [0.0, 0.0, -0.012]  # between the strokes the person slumped 12 mm
    monitor = HeadMonitor(lambda: measured.pop(0), planned, default_head(), max_shift_m=0.005)
    ex, fake, _ = make_executor(checked)
    ex.head_monitor = monitor
    assert ex.execute(checked).completed  # first stroke: the head is where it was planned
    fake.calls.clear()
    result = ex.execute(checked)  # second stroke: it moved
    assert not result.completed and result.samples_sent == 0
    assert "head moved: 12.0 mm" in result.aborted_reason and "re-plan" in result.aborted_reason
    assert fake.calls == []  # refused before connecting: nothing reached the arm

    replanned = []
    ex, fake, _ = make_executor(checked)
    moved = planned.copy()
    moved[:3, 3] += [0.0, 0.0, -0.012]  # away from the tool: the old plan stays outside the head
    ex.head_monitor = HeadMonitor(lambda: moved, planned, default_head(), max_shift_m=0.005)
    ex.replan = lambda old, motion: replanned.append(motion) or old  # the planner's hook (here: the same plan)
    result = ex.execute(checked)
    assert result.completed and len(replanned) == 1 and replanned[0].shift_m == pytest.approx(0.012)
    assert any(line.startswith("re-planned: head moved") for line in result.log)
    np.testing.assert_allclose(ex.T_base_head, moved)  # the watchdog checks against the new head pose


def test_xarm_run_log_says_why_when_the_arm_cannot_be_reached(checked, tmp_path):
    from hairbot.executors.runlog import RunLog, read_run_log

    ex, fake, _ = make_executor(checked)

    def refuse():
        raise Exception("connect socket failed")

    fake.connect = refuse
    ex.attach_run_log(RunLog(tmp_path / "run.jsonl"))
    with pytest.raises(ExecutionError, match="cannot connect"):
        ex.execute(checked)
    ex.run_log.close()
    record = read_run_log(tmp_path / "run.jsonl")
    assert record.stop["completed"] is False and "cannot connect to the controller at 192.0.2.1" in record.stop_reason
    assert record.plan is not None and len(record.command_q) == 0


def test_xarm_refuses_a_plan_that_would_enter_the_head_at_its_measured_pose(checked):
    """The head moved 8 mm toward the tool (under the monitor's 10 mm): the old plan would go 8 mm deep."""
    from hairbot.head import default_head
    from hairbot.robot.head_pose import HeadMonitor
    from hairbot.robot.model import default_robot

    robot = default_robot()
    axis = checked.tool_axis_head[checked.segment("stroke")].mean(axis=0)
    shift = np.eye(4)
    shift[:3, 3] = 0.008 * axis / np.linalg.norm(axis)  # head frame: toward the flange
    T_measured = robot.T_base_head @ shift
    ex, fake, _ = make_executor(checked)
    ex.head_monitor = HeadMonitor(lambda: T_measured, robot.T_base_head, default_head(), max_shift_m=0.01)
    result = ex.execute(checked)
    assert not result.completed and result.samples_sent == 0 and fake.calls == []  # nothing reached the arm
    assert "the planned tool tip goes" in result.aborted_reason and "mm into the head" in result.aborted_reason
