"""`hairbot train`: the toy phase end to end and resumed, a JSON summary on stdout; bad input stops it with one
line on stderr and exit status 2, before any training."""

from __future__ import annotations

import json

import pytest

from hairbot import cli


def run_cli(argv, capsys):
    code = cli.main(["train", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, *expected):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("hairbot train: error: "), lines[0]
    for text in expected:
        assert text in lines[0], lines[0]


def test_toy_runs_end_to_end_and_resumes(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = run_cli(["toy", "--out", str(out), "--steps", "5"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert (summary["task"], summary["start_step"], summary["step"], summary["world_size"]) == ("toy", 0, 5, 1)
    assert {"total", "mse", "l1", "lr", "grad_norm"} <= set(summary["losses"])
    assert "step" in err  # the progress bar went to stderr
    for name in ("config.json", "log.csv", "loss.png", "checkpoints/step-00000005.json"):
        assert (out / name).is_file(), name

    code, stdout, err = run_cli(["toy", "--out", str(out), "--steps", "10", "--resume", "--no-progress"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert (summary["start_step"], summary["step"]) == (5, 10)
    assert summary["eval"]  # the toy preset evaluates every 10 steps
    assert err == ""


@pytest.fixture()
def run_dir(tmp_path, capsys):
    """A toy run folder with a checkpoint at step 2."""
    code, _, err = run_cli(["toy", "--out", str(tmp_path / "done"), "--steps", "2", "--no-progress"], capsys)
    assert code == 0, err
    return tmp_path / "done"


def test_bad_input_is_one_line_and_exit_2(tmp_path, run_dir, capsys):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "bad.json").write_text('{"steps": 3, "bogus": 1}')
    cases = [
        (["pretrain", "--out", str(tmp_path / "o")], "--data: phase 'pretrain' needs a dataset folder"),
        (["pretrain", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "o")], "no such folder"),
        (["dynamics", "--data", str(tmp_path / "a_file"), "--out", str(tmp_path / "o")], "is a file, not a dataset"),
        (["pretrain", "--data", str(tmp_path), "--out", str(tmp_path / "o")], "no dataset manifest"),
        (["toy", "--out", str(tmp_path / "a_file")], "--out", "exists and is not a folder"),
        (["toy", "--out", str(tmp_path / "o"), "--config", "nope"], "expected a preset name (toy, pretrain-cpu"),
        (["toy", "--out", str(tmp_path / "o"), "--config", str(tmp_path / "bad.json")], "unknown fields ['bogus']"),
        (["toy", "--out", str(tmp_path / "o"), "--steps", "0"], "--steps: expected an integer >= 1, got 0"),
        (["toy", "--out", str(tmp_path / "o"), "--device", "tpu"], "TrainConfig.device: expected"),
        (["toy", "--out", str(tmp_path / "o"), "--resume"], "--resume, but it holds no complete checkpoint"),
        (["toy", "--out", str(run_dir)], "holds checkpoints already"),
        (["toy", "--out", str(run_dir), "--resume", "--config", '{"preset": "toy", "lr": 0.5}'], "another config"),
        (["toy", "--out", str(run_dir), "--resume", "--config", '{"preset": "toy", "seed": 3}'], "seed 0 -> 3"),
    ]
    for argv, *expected in cases:
        code, stdout, err = run_cli(argv, capsys)
        one_line_error(code, err, *expected)
        assert stdout == ""
    assert not (tmp_path / "o").exists()  # nothing was written for the refused runs


def test_an_unknown_phase_is_refused_by_argparse(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["train", "nope", "--out", "x"])
    assert info.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err
