"""The estimator end to end on a small rendered case, its quality screen, and the `hairbot perceive` command."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from hairbot.perception.cameras import Intrinsics
from hairbot.perception.capture import CaptureConfig, sphere_poses
from hairbot.perception.exceptions import PerceptionError, ViewError
from hairbot.perception.pipeline import PerceptionConfig, estimate_state, view_quality
from hairbot.perception.simulate import render_views, simulated_hair, state_errors

K = Intrinsics.d405().scaled(160, 90)


@pytest.fixture(scope="module")
def case():
    strands = simulated_hair("pixie", seed=0, strands=120, vertices=16)
    views = [r.view for r in render_views(strands, sphere_poses(CaptureConfig(views=6)), K)]
    return strands, views


def test_small_rendered_case_is_accurate(case):
    strands, views = case
    result = estimate_state(views)
    assert result.views == [v.name for v in views] and not result.skipped
    errors = state_errors(result.state, strands, result.points)
    # Measured on this tiny case (6 views of 160 x 90, 120 strands x 16 vertices): CD 3.2 mm mean, 9.1 mm p90,
    # Err_ori 20 deg mean (state protocol); at 320 x 180 and 200 x 32 pixie scores 2.7 mm and 10 deg.
    assert errors["cd_point_mean_m"] < 0.006 and errors["cd_point_p90_m"] < 0.015
    assert errors["err_ori_mean_deg"] < 25.0
    assert errors["points_cd_mean_m"] < 0.006


def test_saturated_and_blurred_views_are_reported_and_skipped(case):
    _, views = case
    config = PerceptionConfig()
    assert all(view_quality(v, config) is None for v in views)
    burnt = views[1].__class__(**{**views[1].__dict__, "rgb": np.full_like(views[1].rgb, 255)})
    blurred = views[2].__class__(**{**views[2].__dict__, "rgb": cv2.GaussianBlur(views[2].rgb, (0, 0), 2.0)})
    assert view_quality(burnt, config).startswith("saturated")
    assert view_quality(blurred, config).startswith("blurred")
    result = estimate_state([views[0], burnt, blurred, *views[3:]])
    assert set(result.skipped) == {views[1].name, views[2].name}
    assert views[1].name not in result.views


def test_bad_view_names_the_view_and_too_few_views_fail(case):
    _, views = case
    empty = views[3].__class__(**{**views[3].__dict__, "mask": np.zeros_like(views[3].mask)})
    with pytest.raises(ViewError, match=f"view '{views[3].name}': no hair in the mask"):
        estimate_state([*views[:3], empty])
    blurred = views[1].__class__(**{**views[1].__dict__, "rgb": cv2.GaussianBlur(views[1].rgb, (0, 0), 2.0)})
    with pytest.raises(PerceptionError, match="1 of 2 views are usable"):
        estimate_state([views[0], blurred])


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hairbot.cli", *args], capture_output=True, text=True, timeout=120)


def test_perceive_command_writes_images_state_and_errors(tmp_path):
    out = tmp_path / "run"
    done = run_cli(
        "perceive", "--views", "4", "--width", "96", "--strands", "60", "--vertices", "12",
        "--poses", "sphere", "--style", "pixie", "--out", str(out), "--save-views", str(tmp_path / "capture"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert json.loads((out / "errors.json").read_text()) == report
    for key in ("cd_point_mean_m", "cd_point_p90_m", "err_ori_mean_deg", "err_ori_p90_deg", "views", "wall_s"):
        assert np.isfinite(report[key]), key
    assert report["views"] == 4
    for kind in ("rgb", "orientation", "confidence"):
        assert (out / "views" / f"view_00_{kind}.png").is_file()
    from hairbot.state.grid import HairState

    assert HairState.load(out / "state.npz").occupancy.sum() > 0
    assert "perceive:" in done.stderr  # progress on stderr
    again = run_cli("perceive", "--from", str(tmp_path / "capture"), "--out", str(tmp_path / "again"), "--no-images")
    assert again.returncode == 0, again.stderr
    estimate = json.loads((tmp_path / "again" / "estimate.json").read_text())
    assert estimate["views"] == 4 and "cd_point_mean_m" not in estimate  # no ground truth in a capture folder


@pytest.mark.parametrize(
    "args, message",
    [
        (["--views", "1"], "--views: expected an integer >= 2"),
        (["--style", "mohawk"], "unknown hairstyle 'mohawk'"),
    ],
)
def test_perceive_bad_arguments_are_one_line_errors(tmp_path, args, message):
    done = run_cli("perceive", *args, "--out", str(tmp_path / "x"))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("hairbot perceive: error: ")
    assert message in done.stderr and "Traceback" not in done.stderr


def test_point_errors_equal_the_metrics_summary():
    from hairbot.metrics import summary
    from hairbot.perception.simulate import point_errors

    rng = np.random.default_rng(0)
    a = rng.normal(size=(300, 3)) * 0.05
    b = a + rng.normal(size=(300, 3)) * 0.003
    da = rng.normal(size=(300, 3))
    db = da + rng.normal(size=(300, 3)) * 0.2
    s, p = summary(a, da, b, db)["all"], point_errors(a, da, b, db)
    for ours, theirs in (("cd_mean", ("cd_point", "mean")), ("cd_p90", ("cd_point", "p90")),
                         ("ori_mean", ("err_ori", "mean")), ("ori_p90", ("err_ori", "p90"))):  # fmt: skip
        assert p[ours] == pytest.approx(s[theirs[0]][theirs[1]], rel=1e-9)


def test_simulated_capture_observes_strands():
    from hairbot.perception.simulate import SimulatedCapture

    strands = simulated_hair("pixie", seed=1, strands=60, vertices=12)
    capture = SimulatedCapture(views=4, poses="sphere", intrinsics=Intrinsics.d405().scaled(96, 54))
    result = capture.observe(strands)
    assert len(result.views) == 4 and result.state.occupancy.sum() > 0
