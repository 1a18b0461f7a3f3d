"""What a new user meets on a fresh clone: bad input stops a command before any work with one line on stderr
(exit status 2, no traceback), `--help` is instant (no heavy imports), forces are printed in mN and the
README's headless note is there."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hairbot import cli
from hairbot.commands.execute import format_force, sim_report_line

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "scenes" / "strokes" / "example_stroke.json"
HEAVY = ("warp", "torch", "mujoco", "cv2", "zarr", "hairbot.sim", "hairbot.scene", "hairbot.robot")


def cuda_available() -> bool:
    import warp as wp

    return wp.get_cuda_device_count() > 0


@pytest.fixture()
def files(tmp_path):
    """A plain file, a stroke file without poses, a text file named .npz and a .npy array."""
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "empty_stroke.json").write_text('{"frame": "head", "poses": []}')
    (tmp_path / "notes.npz").write_text("hello")
    np.save(tmp_path / "array.npy", np.zeros(3))
    return tmp_path


def one_line_error(code: int, err: str, command: str, *expected: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith(f"{command}: error: "), lines[0]
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]


def run_cli(argv, capsys) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# --- item 2: one-line errors, before any work ------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, expected",
    [
        (["sim", "--out", "{d}/a_file", "--steps", "5"], ("--out", "exists and is not a folder")),
        (["sim", "--out", "{d}/a_file/below", "--steps", "5"], ("--out", "is a file, not a folder")),
        (["sim", "--out", "{d}/o", "--strands", "0"], ("--strands", ">= 1", "got 0")),
        (["sim", "--out", "{d}/o", "--vertices", "1"], ("--vertices", ">= 2")),
        (["sim", "--out", "{d}/o", "--steps", "0"], ("--steps", ">= 1")),
        (["sim", "--out", "{d}/o", "--style", "nope"], ("unknown hairstyle 'nope'",)),
        (["styles", "--out", "{d}/a_file"], ("--out", "exists and is not a folder")),
        (["styles", "--list", "--only", "nope"], ("--only", "unknown hairstyle 'nope'")),
        (["styles", "--list", "--strands", "0"], ("--strands",)),
        (["show", "{d}/notes.npz"], ("notes.npz", "not a hairbot state/strands file")),
        (["show", "{d}/array.npy"], ("array.npy", "not a hairbot state/strands file")),
        (["show", "{d}/empty_stroke.json"], ("not a hairbot state/strands file",)),
        (["show", "{d}/missing.npz"], ("missing.npz", "no such file")),
        (["show", "{d}/notes.npz", "--out", "{d}"], ("--out", "is a folder")),
        (["execute", "--stroke", "{d}/empty_stroke.json"], ("empty_stroke.json", "at least 2 poses", "got 0")),
        (["execute", "--stroke", str(EXAMPLE), "--json", "{d}"], ("--json", "is a folder")),
        (
            ["execute", "--stroke", str(EXAMPLE), "--sim", "--out", "{d}/a_file"],
            ("--out", "exists and is not a folder"),
        ),
        (["execute", "--stroke", str(EXAMPLE), "--sim", "--style", "nope"], ("unknown hairstyle 'nope'",)),
        (["execute", "--stroke", str(EXAMPLE), "--out", "{d}/o"], ("--out", "--sim")),
    ],
)
def test_bad_input_is_one_line_before_any_work(argv, expected, files, capsys):
    argv = [a.replace("{d}", str(files)) for a in argv]
    code, out, err = run_cli(argv, capsys)
    one_line_error(code, err, f"hairbot {argv[0]}", *expected)
    assert not (files / "o").exists() and sorted(p.name for p in files.iterdir()) == [
        "a_file",
        "array.npy",
        "empty_stroke.json",
        "notes.npz",
    ]  # nothing written


def test_a_cuda_device_on_a_machine_without_one_is_one_line(files, capsys):
    if cuda_available():
        pytest.skip("this machine has a CUDA device")
    for argv in (
        ["sim", "--out", str(files / "o"), "--device", "cuda:0"],
        ["execute", "--stroke", str(EXAMPLE), "--sim", "--device", "cuda:0"],
    ):
        code, out, err = run_cli(argv, capsys)
        one_line_error(code, err, f"hairbot {argv[0]}", "--device cuda:0", "no CUDA device")
    code, out, err = run_cli(["sim", "--out", str(files / "o"), "--device", "gpu"], capsys)
    one_line_error(code, err, "hairbot sim", "--device", "expected cpu, cuda or cuda:N")


def test_the_sim_command_error_has_no_traceback_in_a_fresh_process(files):
    done = subprocess.run(
        [sys.executable, "-m", "hairbot.cli", "sim", "--out", str(files / "a_file"), "--steps", "5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    one_line_error(done.returncode, done.stderr, "hairbot sim", "exists and is not a folder")
    assert done.stdout == ""


@pytest.mark.parametrize(
    "script, argv, expected",
    [
        ("batched_strokes.py", ["--worlds", "0"], ("--worlds", ">= 1", "got 0")),
        ("batched_strokes.py", ["--style", "nope"], ("unknown hairstyle 'nope'",)),
        ("batched_strokes.py", ["--strands", "-3"], ("--strands", "got -3")),
        ("stroke_demo.py", ["--vertices", "1"], ("--vertices", ">= 2")),
        ("stroke_demo.py", ["--stroke", "{d}/empty_stroke.json"], ("at least 2 poses",)),
        ("stroke_demo.py", ["--out", "{d}/a_file"], ("--out", "exists and is not a folder")),
    ],
)
def test_scene_scripts_reject_bad_options_in_one_line(script, argv, expected, files):
    argv = [a.replace("{d}", str(files)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(files / "o")]
    done = subprocess.run(
        [sys.executable, str(ROOT / "scenes" / script), *argv],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    one_line_error(done.returncode, done.stderr, script, *expected)
    assert done.stdout == "" and not (files / "o").exists()


def test_stroke_files_without_poses_are_stroke_errors(tmp_path):
    from hairbot.stroke import Stroke, StrokeError

    for text, expected in (
        ('{"poses": []}', "got 0 poses"),
        ('{"poses": [{"tip": [0, 0, 0], "axis": [0, 0, 1]}]}', "got 1 poses"),
        ('{"poses": {}}', "got a dict"),
    ):
        path = tmp_path / "s.json"
        path.write_text(text)
        with pytest.raises(StrokeError, match=expected):
            Stroke.load(path)
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(StrokeError, match="cannot read"):
        Stroke.load(tmp_path / "bin.json")
    with pytest.raises(StrokeError, match=r"\[T>=2, 3\]"):
        Stroke.from_tips(np.zeros((0,)), np.zeros((0,)))


def test_demo_sizes_are_not_silently_replaced():
    """--strands 0 used to fall back to the preset's count (`strands or preset`); now None alone means that."""
    from hairbot.demos.sim_stroke import DemoConfig, demo_hair
    from hairbot.errors import ConfigError

    with pytest.raises(ConfigError, match="strands"):
        DemoConfig(strands=0).validate()
    with pytest.raises(ConfigError, match="vertices"):
        DemoConfig(vertices=1).validate()
    with pytest.raises(ConfigError):
        demo_hair("cpu-small", strands=0)
    assert demo_hair("cpu-small", strands=3, vertices=4).positions.shape == (3, 4, 3)


# --- item 3: Warp quiet, stdout machine-readable ----------------------------------------------------------
def test_sim_stdout_is_only_json(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "hairbot.cli",
            "sim",
            "--strands",
            "20",
            "--vertices",
            "8",
            "--steps",
            "5",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)
    assert summary["steps"] == 5 and summary["strands"] == 20
    for noise in ("Warp", "Module ", "initialized", "Devices:", "Kernel cache"):
        assert noise not in done.stdout
        assert noise not in done.stderr.replace("--verbose", "")
    assert "Could not find or load the NVIDIA CUDA driver" not in done.stderr
    verbose = subprocess.run(
        [
            sys.executable,
            "-m",
            "hairbot.cli",
            "sim",
            "--verbose",
            "--strands",
            "20",
            "--vertices",
            "8",
            "--steps",
            "2",
            "--no-progress",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert verbose.returncode == 0 and "Warp " in verbose.stdout + verbose.stderr


def test_verbose_is_accepted_before_and_after_the_subcommand():
    parser = cli.build_parser()
    assert parser.parse_args(["--verbose", "styles", "--list"]).verbose is True
    assert parser.parse_args(["styles", "--list", "-v"]).verbose is True
    assert parser.parse_args(["data", "info", "x", "--verbose"]).verbose is True
    assert parser.parse_args(["styles", "--list"]).verbose is False


# --- item 5: forces in mN ---------------------------------------------------------------------------------
def test_hair_forces_are_printed_in_millinewtons():
    assert format_force(0.000492) == "0.492 mN"
    assert format_force(0.0018959) == "1.896 mN"
    assert format_force(4.2e-6) == "4.2e-03 mN"
    assert format_force(0.0) == "0 mN"
    line = sim_report_line(True, "", np.array([0.0, 3.1e-4, 4.92e-4]), np.arange(200) < 81)
    assert line == "sim: completed; 3 steps, max hair force 0.492 mN, 81 of 200 strands moved > 5 mm"
    assert " N" not in line.replace(" mN", "")


# --- item 6: --help imports nothing heavy -----------------------------------------------------------------
def test_the_parser_imports_no_heavy_package():
    code = (
        "import sys; from hairbot.cli import build_parser; p = build_parser(); p.format_help(); "
        "[a.choices[c].format_help() for a in p._actions if hasattr(a, 'choices') and isinstance(a.choices, dict) "
        "for c in a.choices]; "
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    for argv in (["--help"], ["sim", "--help"], ["show", "--help"], ["execute", "--help"], ["styles", "--help"]):
        done = subprocess.run(
            [sys.executable, "-X", "importtime", "-m", "hairbot.cli", *argv],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0 and "usage: hairbot" in done.stdout
        imported = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if "|" in line}
        assert not imported & set(HEAVY), (argv, sorted(imported & set(HEAVY)))


# --- item 7: README -----------------------------------------------------------------------------------------
def test_readme_runs_the_settled_demo_and_explains_the_viewer_needs_a_display():
    text = (ROOT / "README.md").read_text()
    assert "hairbot sim --preset cpu-small --out out/\n" in text and "--steps 200" not in text
    assert "needs a display" in text and "MUJOCO_GL=egl python scenes/stroke_demo.py" in text
    assert "--verbose" in text
