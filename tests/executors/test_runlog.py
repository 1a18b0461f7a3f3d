"""Run logs: what is written reads back (arrays, lines, the stop reason); non-finite numbers become null."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hairbot.executors.runlog import RunLog, RunLogError, read_run_log


def test_run_log_round_trip(tmp_path):
    clock = [10.0]
    path = tmp_path / "logs" / "run.jsonl"
    with RunLog(path, clock=lambda: clock[0]) as log:
        log.header("xarm", "192.0.2.1")
        log.write("calibration", T_flange_camera=np.eye(4), source="test")
        for k in range(3):
            clock[0] = 10.0 + 0.01 * k
            log.write("command", k=k, q=np.full(6, 0.1 * k))
        log.write("state", q=np.arange(6.0), error=np.int64(0), warn=0, state=1)
        log.write("check", rule="watchdog", passed=np.bool_(True), value=math.inf, limit=0.03, unit="rad")
        log.write("stop", completed=True, reason="", samples_sent=3, trip=None)
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [line["kind"] for line in lines] == ["header", "calibration", "command", "command", "command", "state",
                                                "check", "stop"]  # fmt: skip
    assert lines[0]["t"] == 0.0 and lines[4]["t"] == pytest.approx(0.02)  # seconds since the log opened
    assert lines[6]["value"] is None  # inf -> null
    record = read_run_log(path)
    np.testing.assert_allclose(record.command_t, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(record.command_q[2], np.full(6, 0.2))
    np.testing.assert_allclose(record.state_q, [np.arange(6.0)])
    assert record.state_source == ["report"]  # (a line without a source: a report packet)
    assert record.calibration[0]["T_flange_camera"] == np.eye(4).tolist() and record.stop_reason == "completed"
    assert record.header["ip"] == "192.0.2.1" and record.checks[0]["passed"] is True


def test_a_log_cut_off_reads_and_says_so_and_bad_kinds_are_refused(tmp_path):
    path = tmp_path / "run.jsonl"
    log = RunLog(path)
    log.header("xarm", "x")
    with pytest.raises(RunLogError, match="expected a kind"):
        log.write("comand", k=0)
    log.close()
    log.write("command", k=0, q=[0] * 6)  # after close: ignored
    assert read_run_log(path).stop_reason == "no stop line (the run was cut off)"
    (tmp_path / "v2.jsonl").write_text('{"t": 0, "kind": "header", "format": "hairbot-runlog", "version": 2}\n')
    with pytest.raises(RunLogError, match="expected version 1"):
        read_run_log(tmp_path / "v2.jsonl")
