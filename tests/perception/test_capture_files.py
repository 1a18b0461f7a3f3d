"""Capture folders: views round-trip through files, broken folders give one-line errors naming the file, and
`hairbot perceive --from` reports a bad view by name."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from hairbot.errors import HairFileError
from hairbot.perception.cameras import Intrinsics
from hairbot.perception.capture import CaptureConfig, sphere_poses
from hairbot.perception.capture_files import DEPTH_SCALE_M, load_views, save_views
from hairbot.perception.simulate import render_views, simulated_hair


@pytest.fixture(scope="module")
def views():
    strands = simulated_hair("pixie", seed=2, strands=60, vertices=12)
    poses = sphere_poses(CaptureConfig(views=3))
    return [r.view for r in render_views(strands, poses, Intrinsics.d405().scaled(96, 54))]


def test_views_round_trip(tmp_path, views):
    save_views(views, tmp_path)
    back = load_views(tmp_path)
    assert [v.name for v in back] == [v.name for v in views]
    for a, b in zip(views, back):
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.mask, b.mask)
        np.testing.assert_allclose(b.depth, a.depth, atol=DEPTH_SCALE_M / 2 + 1e-6)
        np.testing.assert_allclose(b.T_head_cam, a.T_head_cam)
        assert b.intrinsics == a.intrinsics
        b.validate()


def test_broken_folders_name_the_file(tmp_path, views):
    with pytest.raises(HairFileError, match="views.json: no such file"):
        load_views(tmp_path)
    save_views(views, tmp_path)
    (tmp_path / f"{views[1].name}_mask.png").unlink()
    with pytest.raises(HairFileError, match=f"{views[1].name}_mask.png: no such file"):
        load_views(tmp_path)
    save_views(views, tmp_path)
    cv2.imwrite(str(tmp_path / f"{views[0].name}_depth.png"), np.zeros((54, 96), np.uint8))
    with pytest.raises(HairFileError, match="expected a 16-bit single-channel"):
        load_views(tmp_path)
    (tmp_path / "views.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(HairFileError, match="expected format 'hairbot.Capture'"):
        load_views(tmp_path)


def test_perceive_from_a_folder_names_a_bad_view(tmp_path, views):
    save_views(views, tmp_path / "cap")
    cv2.imwrite(str(tmp_path / "cap" / f"{views[2].name}_mask.png"), np.zeros((54, 96), np.uint8))
    done = subprocess.run(
        [sys.executable, "-m", "hairbot.cli", "perceive", "--from", str(tmp_path / "cap"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last == f"hairbot perceive: error: view '{views[2].name}': no hair in the mask"
