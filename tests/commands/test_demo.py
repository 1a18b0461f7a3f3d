"""`hairbot demo` at a tiny size: the files, the JSON's documented keys and types; bad options are one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.commands.test_errors import one_line_error


def hairbot(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hairbot.cli", *args], capture_output=True, text=True, timeout=600)


def test_hairbot_demo_writes_the_episode_its_pictures_and_a_summary(tmp_path):
    out = tmp_path / "demo"
    tiny = ("--case", "easy", "--strands", "30", "--vertices", "8", "--samples", "3", "--steps", "2")
    tiny += ("--dynamics", "identity")
    done = hairbot("demo", *tiny, "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    printed = json.loads(done.stdout)  # stdout is only the JSON summary; the bar is on stderr
    assert "Warp" not in done.stdout and "demo" in done.stderr and "step" in done.stderr
    doc = json.loads((out / "episode.json").read_text())
    errors = doc["relative_error"]
    assert isinstance(errors, list) and errors[0] == 1.0 and 2 <= len(errors) <= 3
    assert all(isinstance(e, float) for e in errors)
    assert isinstance(doc["success"], bool) and isinstance(doc["threshold"], float) and doc["threshold"] == 0.9
    assert isinstance(doc["plan_wall_s"], list) and len(doc["plan_wall_s"]) == len(errors) - 1
    assert len(doc["strokes"]) == len(errors) - 1
    for stroke in doc["strokes"]:
        assert stroke["frame"] == "head" and len(stroke["poses"]) >= 2
    assert all(p["checks_passed"] for p in doc["plans"])
    assert doc["settings"]["mppi"]["num_samples"] == 3 and doc["settings"]["dynamics"] == "identity"
    assert doc["settings"]["gravity_mode"] == "always" and doc["settings"]["settle_s_gravity"] > 0
    assert doc["settings"]["preset"] == "cpu-small"
    assert printed["relative_error"] == errors and printed["success"] == doc["success"]
    assert (out / "episode.png").stat().st_size > 1000 and (out / "error.png").stat().st_size > 1000
    with np.load(out / "strands.npz") as saved:  # what `hairbot view` plays back
        assert saved["steps"].shape[0] == doc["steps"] and saved["goal"].shape == saved["initial"].shape


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (("--style", "mohawk"), "--style 'mohawk': unknown hairstyle"),
        (("--case", "messy"), "--case 'messy': expected one of easy, medium, hard"),
        (("--steps", "0"), "--steps: expected an integer >= 1"),
        (("--dynamics", "neural"), "--dynamics 'neural'"),
        (("--dynamics", "learned", "--model", "no/such/run"), "no/such/run: no such folder"),
        (("--gravity", "sideways"), "--gravity 'sideways': expected one of always, off"),
        (("--preset", "stiff"), "--preset 'stiff': expected one of paper, cpu-small, physical"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path, args, expected):
    done = hairbot("demo", *args, "--out", str(tmp_path / "x"))
    one_line_error(done.returncode, done.stderr, "hairbot demo", expected)
    assert not (tmp_path / "x").exists()


def test_out_naming_a_file_is_a_one_line_error(tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    done = hairbot("demo", "--out", str(tmp_path / "a_file"))
    one_line_error(done.returncode, done.stderr, "hairbot demo", "exists and is not a folder")


def test_hairbot_demo_runs_the_physical_preset(tmp_path):
    """Cosserat hair through the whole loop: settled (damped), messed, planned for and combed."""
    out = tmp_path / "demo"
    tiny = ("--case", "easy", "--strands", "20", "--vertices", "8", "--samples", "2", "--steps", "1")
    done = hairbot("demo", *tiny, "--dynamics", "identity", "--preset", "physical", "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    doc = json.loads((out / "episode.json").read_text())
    assert doc["settings"]["preset"] == "physical" and len(doc["relative_error"]) == 2
    assert all(np.isfinite(doc["relative_error"]))
