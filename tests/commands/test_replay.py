"""`hairbot replay`: a run log re-run in the MuJoCo scene (headless) -> PNG strip + JSON; bad logs are one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hairbot import cli
from hairbot.assets import REPO_ROOT
from hairbot.executors.runlog import RunLog
from hairbot.robot.plan import plan_stroke
from hairbot.stroke import Stroke


@pytest.fixture(scope="module")
def checked():
    return plan_stroke(Stroke.load(REPO_ROOT / "scenes" / "strokes" / "example_stroke.json"))


def write_log(path, checked, stop_after: int):
    """A run as the executor logs it: plan, targets at 100 Hz, reports every 20 targets lagging by 3."""
    clock = [0.0]
    log = RunLog(path, clock=lambda: clock[0])
    log.header("xarm", "127.0.0.1")
    log.write("config", xarm={"ip": "127.0.0.1"})
    log.write("plan", rate_hz=100.0, t=checked.t, q=checked.q, segments=[], checks=[], passed=True)
    for k in range(stop_after):
        clock[0] = 0.01 * k
        log.write("command", k=k, q=checked.q[k])
        if k % 20 == 19:
            log.write("state", q=checked.q[k - 3], error=0, warn=0, state=1)
    log.write("stop", completed=False, reason="watchdog: tracking (test)", samples_sent=stop_after, trip=None)
    log.close()


def test_replay_writes_a_strip_and_a_summary(tmp_path, checked, capsys):
    write_log(tmp_path / "run.jsonl", checked, stop_after=240)
    out = tmp_path / "replay"
    code = cli.main(["replay", str(tmp_path / "run.jsonl"), "--out", str(out), "--frames", "2", "--size", "96x64"])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    from PIL import Image

    strip = np.asarray(Image.open(out / "replay.png"))
    assert strip.shape[:2] == (24 + 2 * 64, 2 * 96)  # title bar, commanded row, reported row
    assert strip[24:].std() > 10  # the scene was drawn
    summary = json.loads((out / "replay.json").read_text())
    assert summary["commands"] == 240 and summary["reports"] == 12
    assert summary["stop_reason"] == "watchdog: tracking (test)"
    step = np.abs(np.diff(checked.q[:240], axis=0)).max()
    assert 0 < summary["max_tracking_error_deg"] <= np.degrees(3 * step) + 1e-9  # 3 targets of lag
    assert summary["min_tip_clearance_m"] > 0.0  # the planned tip stays on or outside the head
    assert "replay: 240 targets, 12 reports" in stdout


@pytest.mark.parametrize(
    "content, message",
    [
        ('{"kind": "config"}\n', "not a hairbot-runlog header"),
        ('{"t": 0, "kind": "header", "format": "hairbot-runlog", "version": 1}\n{"kind": "command"}\n', "line 2"),
        ("not json\n", "line 1"),
    ],
)
def test_replay_of_a_bad_log_is_one_line(tmp_path, content, message, capsys):
    path = tmp_path / "bad.jsonl"
    path.write_text(content)
    code = cli.main(["replay", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0] and err[0].startswith("hairbot replay: error:")
    code = cli.main(["replay", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "out")])
    assert code == 2 and "cannot read" in capsys.readouterr().err
