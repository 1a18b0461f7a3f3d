"""XArmExecutor end to end through the real xarm-python-sdk (`XArmAPI("127.0.0.1")`) and the simulated controller.

The server binds the SDK's fixed ports on 127.0.0.1 (502 needs root); where it cannot, these tests skip. Each
test starts and stops its own server and checks that no thread (server or SDK) outlives it.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from hairbot.assets import REPO_ROOT
from hairbot.executors import XArmConfig, XArmExecutor
from hairbot.executors.xarm import quiet_sdk
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.controller_sim import ControllerConfig, ControllerSimError, ControllerSimServer, SimulatedController
from hairbot.robot.controller_sim.controller import ERROR_COLLISION, ERROR_JOINT_LIMIT, STATE_STOPPED
from hairbot.robot.plan import plan_stroke
from hairbot.stroke import Stroke

pytestmark = pytest.mark.filterwarnings("ignore:The 'warn' method is deprecated:DeprecationWarning")  # the SDK's

TIME_SCALE = 4.0
"""The executor's clock runs this much faster than the wall clock in the stroke tests (8 s stroke in 2 s)."""


@pytest.fixture(scope="module")
def checked():
    return plan_stroke(Stroke.load(REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"))


@pytest.fixture
def sim_server():
    """A simulated controller at home on 127.0.0.1 (report every 50 ms); stopped after the test, threads checked."""
    quiet_sdk()
    before = set(threading.enumerate())
    server = ControllerSimServer(SimulatedController(ControllerConfig(report_period_s=0.05)))
    try:
        server.start()
    except ControllerSimError as exc:
        pytest.skip(f"cannot bind the xArm SDK's fixed ports on 127.0.0.1: {exc}")
    try:
        yield server
    finally:
        server.stop()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and set(threading.enumerate()) - before:
            time.sleep(0.05)
        left = set(threading.enumerate()) - before
        assert not left, f"threads left behind: {[t.name for t in left]}"


def scaled_executor(**config) -> XArmExecutor:
    """The real SDK through the default factory; the trajectory clock runs TIME_SCALE x faster (and the
    watchdog's joint reads come TIME_SCALE x fewer samples apart: the same number per wall-clock second)."""
    from hairbot.executors.watchdog import WatchdogConfig

    config.setdefault("watchdog", WatchdogConfig(poll_every=4 * int(TIME_SCALE)))
    # At 4x a target is due every 2.5 ms of wall time: catching up after a hiccup of the shared host at no more
    # than twice the rate (the default) would never succeed; the rule itself is tested with a fake clock.
    config.setdefault("min_send_interval_fraction", 0.0)
    return XArmExecutor(
        XArmConfig(ip="127.0.0.1", settle_s=0.05, max_lateness_s=1.0, **config),  # 250 ms: the host is shared
        clock=lambda: time.perf_counter() * TIME_SCALE,
        sleep=lambda dt: time.sleep(dt / TIME_SCALE),
    )


def connected_arm():
    from xarm.wrapper import XArmAPI

    arm = XArmAPI("127.0.0.1", is_radian=False)
    assert arm.connected
    return arm


def test_full_stroke_is_streamed_and_the_reported_angles_follow_it(sim_server, checked):
    observer = connected_arm()  # a second client, reading the report stream as the executor streams
    deadline = time.monotonic() + 2.0  # `angles` reads all zeros until the first report packet has arrived
    while time.monotonic() < deadline and not np.allclose(np.radians(observer.angles[:6]), uf850.HOME_Q, atol=1e-4):
        time.sleep(0.01)
    seen = []
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            seen.append((time.perf_counter() * TIME_SCALE, np.radians(observer.angles[:6])))
            time.sleep(0.01)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        result = scaled_executor().execute(checked)
    finally:
        stop.set()
        sampler.join()
    assert result.completed, result.aborted_reason
    assert result.samples_sent == len(checked.t)
    # Every target arrived, in order, as sent (float32 on the wire), in radians.
    targets = np.array([q for _, q in sim_server.controller.events.servo_targets])
    np.testing.assert_allclose(targets, checked.q, atol=1e-5)
    # The arm ended where the trajectory ends (within the lag left when the executor disconnects, which stops
    # the simulated arm at once: 4x speed leaves ~0.2 deg), and the SDK's reports tracked it on the way (the lag,
    # the report period and the time scale make a few degrees of tracking error; a wrong joint order or unit
    # would not).
    np.testing.assert_allclose(sim_server.controller.q, checked.q[-1], atol=math.radians(0.5))
    moving = [q for _, q in seen if np.abs(q - checked.q[0]).max() > 0.05]
    assert len(moving) > 10
    dist = [np.abs(checked.q - q).max(axis=1).min() for q in moving]  # distance to the nearest planned sample
    assert max(dist) < math.radians(5.0)
    observer.disconnect()


def test_reading_the_joint_angles_in_radians_and_degrees(sim_server):
    arm = connected_arm()
    code, rad = arm.get_servo_angle(is_radian=True)
    code_deg, deg = arm.get_servo_angle(is_radian=False)
    assert code == 0 and code_deg == 0 and len(rad) == 7
    np.testing.assert_allclose(rad[:6], uf850.HOME_Q, atol=1e-5)
    np.testing.assert_allclose(deg[:6], np.degrees(uf850.HOME_Q), atol=1e-3)
    arm.disconnect()
    executor = XArmExecutor(XArmConfig(ip="127.0.0.1"))
    executor.connect()
    try:
        np.testing.assert_allclose(executor.read_joint_positions(), uf850.HOME_Q, atol=1e-5)
    finally:
        executor.disconnect()


def test_controller_error_mid_stroke_aborts_stops_and_recovers(sim_server, checked):
    controller = sim_server.controller
    controller.after_servo_commands(40, lambda: controller.inject_error(ERROR_COLLISION))
    result = scaled_executor().execute(checked)
    assert not result.completed and result.samples_sent == 39
    assert "C31 Collision Caused Abnormal Current" in result.aborted_reason
    assert "set_state(4) -> 0" in result.log  # stopped first
    assert result.recovered_to_safe_pose is True  # clean_error, enable, position mode, slow move back
    np.testing.assert_allclose(controller.q, checked.q[0], atol=1e-3)
    assert [code for _, code in controller.events.errors] == [ERROR_COLLISION] and controller.error_code == 0


def test_emergency_stop_button_mid_stroke_leaves_the_arm_stopped(sim_server, checked):
    controller = sim_server.controller
    controller.after_servo_commands(30, controller.press_emergency_stop)
    result = scaled_executor().execute(checked)
    assert not result.completed and result.samples_sent == 29
    assert "code 9" in result.aborted_reason and "not ready" in result.aborted_reason
    assert result.recovered_to_safe_pose is False  # motion_enable is refused while the button is pressed
    assert any("recovery failed" in line for line in result.log)
    held = controller.q.copy()
    time.sleep(0.1)
    controller.advance()
    assert controller.state == STATE_STOPPED and np.abs(controller.q - held).max() < 1e-9


def test_connection_dropped_mid_stroke_aborts_and_the_arm_stays_stopped(sim_server, checked):
    controller = sim_server.controller
    controller.after_servo_commands(30, sim_server.drop_clients)
    result = scaled_executor().execute(checked)
    assert not result.completed and result.samples_sent == 29
    assert "lost the connection to the controller at 127.0.0.1" in result.aborted_reason
    assert "\n" not in result.aborted_reason
    assert result.recovered_to_safe_pose is False  # nothing to recover through: the arm stays stopped
    held = controller.q.copy()
    time.sleep(0.1)
    controller.advance()
    assert controller.state == STATE_STOPPED and np.abs(controller.q - held).max() < 1e-9


def test_sdk_emergency_stop_mid_stroke_stops_the_stream(sim_server, checked):
    controller = sim_server.controller
    executor = scaled_executor(retreat_on_abort=False)
    pressed = threading.Event()
    controller.after_servo_commands(30, pressed.set)

    def press():  # the SDK's emergency_stop(), from another thread while the executor streams
        if pressed.wait(5.0):
            executor.sdk.emergency_stop()

    presser = threading.Thread(target=press)
    presser.start()
    try:
        result = executor.execute(checked)
    finally:
        presser.join()
    assert not result.completed and 30 <= result.samples_sent < len(checked.t)
    assert result.recovered_to_safe_pose is None  # retreat_on_abort=False: stopped, not moved
    assert controller.state == STATE_STOPPED


def test_a_target_beyond_the_joint_limits_raises_a_controller_error(sim_server):
    from xarm.wrapper import XArmAPI

    arm = XArmAPI("127.0.0.1", is_radian=True, check_joint_limit=False)  # skip the SDK's own check
    try:
        assert arm.motion_enable(True) == 0 and arm.set_mode(1) == 0 and arm.set_state(0) == 0
        q = list(uf850.HOME_Q)
        q[2] = uf850.JOINT_UPPER[2] + 0.01  # joint 3 just past its 3.5 deg upper limit
        arm.set_servo_angle_j(q, is_radian=True)
        assert sim_server.controller.error_code == ERROR_JOINT_LIMIT
        assert sim_server.controller.state == STATE_STOPPED
        assert arm.set_servo_angle_j(list(uf850.HOME_Q), is_radian=True) != 0  # refused until cleaned
        assert arm.get_err_warn_code() == (0, [ERROR_JOINT_LIMIT, 0])
    finally:
        arm.disconnect()


def test_a_servo_target_in_position_mode_moves_nothing(sim_server):
    arm = connected_arm()
    try:
        assert arm.motion_enable(True) == 0 and arm.set_mode(0) == 0 and arm.set_state(0) == 0
        q = np.degrees(uf850.HOME_Q)
        q[0] += 1.0
        assert arm.set_servo_angle_j(q.tolist(), is_radian=False) != 0
        time.sleep(0.05)
        sim_server.controller.advance()
        np.testing.assert_allclose(sim_server.controller.q, uf850.HOME_Q, atol=1e-9)
    finally:
        arm.disconnect()


def test_connect_to_an_unreachable_controller_is_one_line():
    import socket

    from hairbot.executors import ExecutionError

    with socket.socket() as probe:
        probe.settimeout(0.5)
        if probe.connect_ex(("127.0.0.1", 502)) == 0:
            pytest.skip("something listens on 127.0.0.1:502")
    executor = XArmExecutor(XArmConfig(ip="127.0.0.1"))
    with pytest.raises(ExecutionError) as info:
        executor.connect()
    message = str(info.value)
    assert "\n" not in message and "127.0.0.1" in message and "connect socket failed" in message
    assert "cable" in message and "switched on" in message


def test_controller_sim_command_serves_until_stopped(capsys):
    """`hairbot controller-sim --port-offset N` (no root needed): one line, then a raw GET_VERSION round trip."""
    import argparse
    import socket
    import struct

    from hairbot.commands import controller_sim

    offset = 20000
    args = argparse.Namespace(host="127.0.0.1", port_offset=offset, lag_ms=20.0, report_hz=5.0, q_start=None)
    stop = threading.Event()
    errors = []

    def serve():
        try:
            controller_sim.run(args, stop)
        except ControllerSimError as exc:
            errors.append(exc)

    thread = threading.Thread(target=serve)
    thread.start()
    try:
        reply = b""
        with socket.socket() as sock:
            sock.settimeout(2.0)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and not errors:
                if sock.connect_ex(("127.0.0.1", 502 + offset)) == 0:
                    break
                time.sleep(0.05)
            if errors:
                pytest.skip(f"cannot bind the offset ports: {errors[0]}")
            sock.sendall(struct.pack(">HHHB", 7, 2, 1, 1))  # trans 7, protocol 2, GET_VERSION
            while len(reply) < 6 or len(reply) < 6 + struct.unpack(">H", reply[4:6])[0]:
                reply += sock.recv(1024)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    assert not thread.is_alive()
    trans, prot, length, register = struct.unpack(">HHHB", reply[:7])
    assert (trans, prot, register, length) == (7, 2, 1, 42)
    assert reply[8:].rstrip(b"\0").decode().startswith("6,12,") and b"v2.6.0" in reply
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and f"commands {502 + offset}" in out[0] and "Ctrl-C" in out[0]


def _model(clock):
    from hairbot.robot.controller_sim.protocol import Reg, Request

    controller = SimulatedController(ControllerConfig(), clock=clock)

    def send(register, params=b""):
        return controller.handle(Request(1, 2, register, bytes(params)))

    return controller, send, Reg


def test_the_joints_follow_a_servo_step_with_the_documented_lag():
    from hairbot.robot.controller_sim.protocol import Status, floats

    now = [100.0]
    controller, send, Reg = _model(lambda: now[0])
    status, _ = send(Reg.MOVE_SERVOJ, floats(uf850.HOME_Q, 7) + floats([], 3))
    assert status & Status.INVALID and status & Status.NOT_READY  # position mode, motors off: refused
    send(Reg.MOTION_EN, [8, 1])
    send(Reg.SET_MODE, [1, 0])
    assert controller.mode == 0  # a mode change waits for set_state(0)
    send(Reg.SET_STATE, [0])
    assert controller.mode == 1 and controller.state == 2
    target = uf850.HOME_Q + np.array([0.1, 0, 0, 0, 0, 0])
    status, _ = send(Reg.MOVE_SERVOJ, floats(target, 7) + floats([], 3))
    assert status == 0
    tau = controller.config.lag_tau_s
    now[0] += tau
    controller.advance()
    assert controller.state == 1
    assert abs((controller.q[0] - uf850.HOME_Q[0]) / 0.1 - (1 - math.exp(-1))) < 0.03  # 63 % after one tau
    now[0] += 10 * tau
    controller.advance()
    np.testing.assert_allclose(controller.q, target, atol=1e-5)


def test_a_planned_joint_move_is_a_synchronous_trapezoid():
    from hairbot.robot.controller_sim.protocol import floats

    now = [100.0]
    controller, send, Reg = _model(lambda: now[0])
    send(Reg.MOTION_EN, [8, 1])
    send(Reg.SET_STATE, [0])
    target = uf850.HOME_Q + np.array([0.5, -0.25, 0, 0, 0, 0])
    send(Reg.MOVE_JOINT, floats(target, 7) + floats([0.5, 5.0, 0.0], 3))  # 0.5 rad/s, 5 rad/s^2
    duration = 0.5 / 0.5 + 0.5 / 5.0  # cruise + one ramp: 1.1 s for the 0.5 rad of joint 1
    now[0] += duration / 2
    controller.advance()
    halfway = (controller.q - uf850.HOME_Q)[:2] / np.array([0.5, -0.25])
    np.testing.assert_allclose(halfway, 0.5, atol=0.03)  # both joints halfway (within the lag) at half time
    now[0] += duration / 2 + 0.3
    controller.advance()
    np.testing.assert_allclose(controller.q, target, atol=1e-4)
    assert controller.state == 2


def test_an_injected_warning_is_reported_named_and_cleaned(sim_server):
    from hairbot.executors.xarm import describe_controller_code

    arm = connected_arm()
    try:
        sim_server.controller.inject_warning(11)
        assert arm.get_err_warn_code() == (0, [0, 11])
        assert describe_controller_code(warn=11) == "W11 Current controller cache is full"
        assert describe_controller_code(error=31, warn=11).startswith("C31 Collision Caused Abnormal Current; W11")
        assert describe_controller_code(error=99) == "C99 Other Errors"  # the SDK table's fallback
        assert arm.clean_warn() == 0 and arm.get_err_warn_code() == (0, [0, 0])
    finally:
        arm.disconnect()


def test_protocol_frames_split_and_the_report_matches_the_sdks_layout():
    import struct

    from hairbot.robot.controller_sim.protocol import (
        REPORT_RICH_PORT,
        REPORT_SIZES,
        ReportFields,
        Request,
        encode_response,
        report_packet,
        split_requests,
    )

    frames = struct.pack(">HHHB", 1, 2, 1, 13) + struct.pack(">HHHBB", 2, 3, 2, 12, 4)  # GET_STATE, SET_STATE(4)
    requests, rest = split_requests(frames + b"\x00\x03")  # and the start of a third frame
    assert requests == [Request(1, 2, 13, b""), Request(2, 3, 12, b"\x04")] and rest == b"\x00\x03"
    assert encode_response(requests[1], 0x10, b"\x07") == struct.pack(">HHHBBB", 2, 3, 3, 12, 0x10, 7)

    quiet_sdk()
    from xarm.x3.report import ReportDataStructure  # the SDK's own description of the rich report

    angles = tuple(float(a) for a in uf850.HOME_Q) + (0.0,)
    fields = ReportFields(
        state=2, mode=1, cmd_num=3, angles_rad=angles, tcp_pose=(351.0, 0.0, 646.0, math.pi, 0.0, 0.0),
        motors_enabled=True, error_code=31, warn_code=11, robot_type=12, axis=6,
    )  # fmt: skip
    packet = report_packet(fields, REPORT_SIZES[REPORT_RICH_PORT])
    report = ReportDataStructure.create(REPORT_RICH_PORT, is_radian=True)
    report.update(packet)
    assert report.data_size == len(packet) == 245 and report.state_mode == (1 << 4) | 2 and report.cmd_num == 3
    np.testing.assert_allclose(report.actual_joint_angle, angles, atol=1e-6)
    np.testing.assert_allclose(report.actual_tcp_pose[:3], [351.0, 0.0, 646.0], atol=1e-3)
    assert (report.error_code, report.warn_code, report.robot_type, report.robot_axis) == (31, 11, 12, 6)
    assert report.motor_enable_status == 0xFF and report.collision_sens in range(6)
