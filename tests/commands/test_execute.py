"""`hairbot execute`: the dry run, its JSON, one-line failures, and a confirmed run against a fake arm."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hairbot import cli
from hairbot.commands import execute as execute_cmd
from hairbot.executors import XArmConfig, XArmExecutor
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.model import REPO_ROOT, default_robot
from hairbot.stroke import Stroke

EXAMPLE = REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"


def run_cli(argv, capsys):
    code = cli.main(["execute", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_dry_run_writes_the_documented_json(tmp_path, capsys):
    out_path = tmp_path / "plan.json"
    code, out, err = run_cli(["--stroke", str(EXAMPLE), "--json", str(out_path)], capsys)
    assert code == 0, err
    assert "dry run: all checks passed" in out and "PASS" in out and "FAIL" not in out
    doc = json.loads(out_path.read_text())
    for key in ("T_head_base", "T_flange_tip", "t", "q", "checks"):
        assert key in doc
    robot = default_robot()
    np.testing.assert_allclose(doc["T_head_base"], robot.T_head_base, atol=1e-12)
    np.testing.assert_allclose(doc["T_flange_tip"], robot.T_flange_tip, atol=1e-12)
    t, q = np.array(doc["t"]), np.array(doc["q"])
    assert q.shape == (len(t), 6) and doc["joint_names"] == list(uf850.JOINT_NAMES)
    np.testing.assert_allclose(np.diff(t), 1.0 / doc["rate_hz"], atol=1e-12)
    np.testing.assert_allclose(q[0], robot.home_q, atol=1e-12)  # a dry run starts at home
    assert all(c["passed"] for c in doc["checks"]) and doc["passed"] is True
    assert {c["rule"] for c in doc["checks"]} >= {
        "eye_keepout",
        "face_keepout",
        "tool_speed_near_head",
        "joint_position",
        "workspace",
        "hair_force",
    }
    # The JSON is self-consistent: FK of q with its own frames puts the tool tip on every stroke pose.
    T_hb, T_ft = np.array(doc["T_head_base"]), np.array(doc["T_flange_tip"])
    tips = (T_hb @ uf850.dh_flange_pose(q) @ T_ft)[:, :3, 3]
    stroke = Stroke.load(EXAMPLE)
    seg = next(s for s in doc["segments"] if s["label"] == "stroke")
    d = np.linalg.norm(tips[seg["start"] : seg["stop"], None] - stroke.tips[None], axis=-1).min(axis=0)
    assert d.max() < 1e-3


def test_unreachable_stroke_exits_nonzero_with_one_line(tmp_path, capsys):
    bad = tmp_path / "far.json"
    Stroke(
        tips=np.array([[0.0, 2.0, 0.2], [0.0, 2.1, 0.2]]), axes=np.array([[0, 0, 1.0], [0, 0, 1.0]]), duration_s=1.0
    ).save(bad)
    code, out, err = run_cli(["--stroke", str(bad)], capsys)
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "unreachable" in lines[0] and "tool pose 0" in lines[0]


def test_stroke_failing_a_check_exits_nonzero_and_still_writes_json(tmp_path, capsys):
    x = np.linspace(0.07, -0.07, 8)
    eye = Stroke.from_tips(np.stack([x, np.full(8, 0.135), np.full(8, 0.01)], 1), np.tile([0, 1.0, 0.3], (8, 1)), 0.05)
    path = tmp_path / "eye.json"
    eye.save(path)
    out_path = tmp_path / "eye_plan.json"
    code, out, err = run_cli(["--stroke", str(path), "--json", str(out_path)], capsys)
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "eye_keepout" in lines[0]
    doc = json.loads(out_path.read_text())
    assert doc["passed"] is False
    assert not next(c for c in doc["checks"] if c["rule"] == "eye_keepout")["passed"]


def test_malformed_stroke_and_bad_arguments(tmp_path, capsys):
    broken = tmp_path / "broken.json"
    broken.write_text('{"poses": [{"tip": [0, 0]}]}')
    code, _, err = run_cli(["--stroke", str(broken)], capsys)
    assert code != 0 and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(["--stroke", str(EXAMPLE), "--execute"], capsys)
    assert code != 0 and "--robot-ip" in err and len(err.strip().splitlines()) == 1


class _Clock:
    now = 0.0

    def __call__(self):
        return self.now

    def sleep(self, dt):
        self.now += dt


def _fake_arm(monkeypatch, checked_start):
    from tests.executors.fake_xarm import FakeXArm

    fake = FakeXArm(angles_rad=checked_start)
    clock = _Clock()
    monkeypatch.setattr(
        execute_cmd,
        "make_xarm_executor",
        lambda ip: XArmExecutor(XArmConfig(ip=ip), sdk_factory=lambda _: fake, clock=clock, sleep=clock.sleep),
    )
    return fake


def test_execute_with_yes_streams_to_the_arm(monkeypatch, tmp_path, capsys):
    fake = _fake_arm(monkeypatch, default_robot().home_q)
    out_path = tmp_path / "run.json"
    code, out, err = run_cli(
        ["--stroke", str(EXAMPLE), "--robot-ip", "192.0.2.1", "--execute", "--yes", "--json", str(out_path),
         "--log", str(tmp_path / "run.jsonl")],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out_path.read_text())
    servo = [c for c in fake.calls if c[0] == "set_servo_angle_j"]
    assert len(servo) == len(doc["t"]) and doc["executed"]["completed"] is True
    np.testing.assert_allclose([c[1][0] for c in servo], np.degrees(doc["q"]), atol=1e-9)
    assert fake.names()[-1] == "disconnect"


def test_execute_without_confirmation_moves_nothing(monkeypatch, capsys):
    fake = _fake_arm(monkeypatch, default_robot().home_q)
    monkeypatch.setattr("builtins.input", lambda prompt: "no")
    code, out, _ = run_cli(["--stroke", str(EXAMPLE), "--robot-ip", "192.0.2.1", "--execute"], capsys)
    assert code != 0 and "nothing moved" in out
    assert "set_servo_angle_j" not in fake.names() and "set_mode" not in fake.names()
    assert fake.names()[-1] == "disconnect"


def test_robot_ip_without_execute_is_a_dry_run_from_the_measured_pose(monkeypatch, capsys):
    q_meas = default_robot().home_q + np.array([0.05, 0, 0, 0, 0, 0])
    fake = _fake_arm(monkeypatch, q_meas)
    code, out, _ = run_cli(["--stroke", str(EXAMPLE), "--robot-ip", "192.0.2.1"], capsys)
    assert code == 0 and "dry run" in out
    assert "set_servo_angle_j" not in fake.names() and "set_mode" not in fake.names()


@pytest.mark.parametrize("argv", [["--q-start", "1,2,3"], ["--q-start", "0,0.26,-0.96,0,-1.22,0", "--robot-ip", "x"]])
def test_q_start_argument_errors(argv, capsys):
    code, _, err = run_cli(["--stroke", str(EXAMPLE), *argv], capsys)
    assert code != 0 and len(err.strip().splitlines()) == 1


# -- against the simulated controller, through the real xArm SDK (skip where the SDK's ports cannot be bound) --
from tests.executors.test_controller_sim import sim_server  # noqa: E402, F401  (the fixture)


@pytest.fixture
def shared_host(monkeypatch):
    """The real SDK and executor, with 0.5 s of streaming lateness allowed (not 50 ms): the test host is shared."""
    monkeypatch.setattr(
        execute_cmd, "make_xarm_executor", lambda ip: XArmExecutor(XArmConfig(ip=ip, max_lateness_s=0.5))
    )


def test_execute_runs_a_whole_stroke_on_the_simulated_controller(sim_server, shared_host, tmp_path, capsys):  # noqa: F811
    calibration = tmp_path / "hand_eye.json"
    calibration.write_text('{"T_flange_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}')
    log = tmp_path / "run.jsonl"
    argv = ["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute", "--yes", "--log", str(log)]
    code, out, err = run_cli([*argv, "--calibration", str(calibration)], capsys)
    assert code == 0, err
    n = len(sim_server.controller.events.servo_targets)
    assert n > 100 and f"executed {n} samples" in out and "arm at 127.0.0.1" in out
    for noise in ("SDK_VERSION", "ROBOT_IP", "[SDK]", "xArm is ready"):  # the SDK's prints and logs stay quiet
        assert noise not in out and noise not in err
    final = np.array(sim_server.controller.events.servo_targets[-1][1])
    np.testing.assert_allclose(sim_server.controller.q, final, atol=np.radians(0.05))  # at rest at the end
    from hairbot.executors.runlog import read_run_log

    record = read_run_log(log)
    assert f"wrote run log {log}" in out and record.stop_reason == "completed" and len(record.command_q) == n
    assert record.calibration[0]["source"] == str(calibration) and "T_flange_camera" in record.calibration[0]


def test_execute_refused_at_the_prompt_moves_nothing(sim_server, monkeypatch, capsys):  # noqa: F811
    monkeypatch.setattr("builtins.input", lambda prompt: "no")
    code, out, _ = run_cli(["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute"], capsys)
    assert code == 1 and "not confirmed; nothing moved" in out
    assert sim_server.controller.events.servo_targets == []
    np.testing.assert_allclose(sim_server.controller.q, uf850.HOME_Q, atol=1e-12)


def test_connection_dropped_mid_stroke_is_one_line_and_leaves_the_arm_stopped(
    sim_server,  # noqa: F811
    shared_host,
    tmp_path,
    capsys,
):
    sim_server.controller.after_servo_commands(30, sim_server.drop_clients)
    argv = ["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute", "--yes", "--log", str(tmp_path / "r")]
    code, out, err = run_cli(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert "aborted after 29 of" in lines[0] and "lost the connection to the controller at 127.0.0.1" in lines[0]
    assert "arm stopped" in lines[0]
    assert sim_server.controller.state == 4


def test_execute_with_no_controller_listening_is_one_line(capsys):
    import socket

    with socket.socket() as probe:
        probe.settimeout(0.5)
        if probe.connect_ex(("127.0.0.1", 502)) == 0:
            pytest.skip("something listens on 127.0.0.1:502")
    code, out, err = run_cli(["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute", "--yes"], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert "cannot connect to the controller at 127.0.0.1" in lines[0] and "cable" in lines[0]
    assert "Traceback" not in err and "SDK_VERSION" not in out


def test_ctrl_c_during_execute_is_one_line(sim_server, shared_host, tmp_path, capsys):  # noqa: F811
    import _thread

    from hairbot.executors.runlog import read_run_log

    sim_server.controller.after_servo_commands(20, _thread.interrupt_main)  # as Ctrl-C would
    log = tmp_path / "run.jsonl"
    argv = ["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute", "--yes", "--log", str(log)]
    code, out, err = run_cli(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "interrupted by the operator (Ctrl-C): arm stopped, motors off" in lines[0]
    assert sim_server.controller.state == 4 and not sim_server.controller.enabled
    assert "Ctrl-C" in read_run_log(log).stop_reason


def test_log_and_calibration_arguments(tmp_path, capsys):
    code, _, err = run_cli(["--stroke", str(EXAMPLE), "--log", str(tmp_path / "r.jsonl")], capsys)
    assert code == 2 and "--execute" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "cal.json"
    bad.write_text("[1, 2]")
    argv = ["--stroke", str(EXAMPLE), "--robot-ip", "192.0.2.1", "--execute", "--calibration", str(bad)]
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and "expected a JSON object" in err and len(err.strip().splitlines()) == 1


def test_arm_config_sets_the_controller_limits_on_the_simulated_controller(sim_server, tmp_path, capsys):  # noqa: F811
    arm = tmp_path / "arm.json"
    arm.write_text('{"max_lateness_s": 0.5, "limits": {"collision_sensitivity": 5, "reduced_tcp_speed_mm_s": 250}}')
    sim_server.controller.after_servo_commands(3, sim_server.controller.press_emergency_stop)  # keep it short
    argv = ["--stroke", str(EXAMPLE), "--robot-ip", "127.0.0.1", "--execute", "--yes", "--log", str(tmp_path / "r")]
    code, out, err = run_cli([*argv, "--arm-config", str(arm)], capsys)
    assert code == 2 and "aborted after 2 of" in err, err  # the limits were set before the first target
    limits = sim_server.controller.limits
    assert limits.collision_sensitivity == 5 and limits.reduced_mode and limits.reduced_tcp_speed_mm_s == 250


def test_arm_config_errors_are_one_line(tmp_path, capsys):
    arm = tmp_path / "arm.json"
    for text, message in (
        ('{"watchdog": {"max_tracking_eror_rad": 0.1}}', "unknown key(s) ['max_tracking_eror_rad']"),
        ('{"limits": {"collision_sensitivity": 0}}', "0 turns collision detection off"),
        ('{"max_lateness_s": "fast"}', "wrong type"),
        ("[1]", "expected a JSON object"),
    ):
        arm.write_text(text)
        code, _, err = run_cli(["--stroke", str(EXAMPLE), "--robot-ip", "192.0.2.1", "--arm-config", str(arm)], capsys)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and message in lines[0], err
