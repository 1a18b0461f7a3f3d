"""Cameras and views: the D405 model, projection round trips, and the one-line errors of bad views."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from hairbot.assets import comb_mjcf_path
from hairbot.perception.cameras import (
    D405_FOVY_DEG,
    Intrinsics,
    View,
    head_to_camera,
    look_at,
    pixel_rays,
    project,
    rigid_problem,
)
from hairbot.perception.exceptions import ViewError

W, H = 64, 48


def test_d405_matches_the_tool_model():
    xml = comb_mjcf_path().read_text()
    camera = re.search(r'<camera name="wrist"[^>]*fovy="([0-9.]+)"[^>]*resolution="(\d+) (\d+)"', xml)
    assert camera is not None
    assert float(camera.group(1)) == D405_FOVY_DEG
    K = Intrinsics.d405()
    assert (K.width, K.height) == (int(camera.group(2)), int(camera.group(3)))
    assert math.isclose(2 * math.degrees(math.atan(0.5 * K.height / K.fy)), D405_FOVY_DEG)
    small = K.scaled(W, H)
    assert math.isclose(small.fx, K.fx * W / K.width) and small.cx == W / 2


def test_look_at_is_rigid_and_looks_at_the_target():
    T = look_at([0.3, -0.2, 0.1], [0.0, 0.0, -0.05])
    assert rigid_problem(T) is None
    target_cam = head_to_camera(np.array([0.0, 0.0, -0.05]), T)
    np.testing.assert_allclose(target_cam[:2], 0.0, atol=1e-12)
    assert target_cam[2] > 0
    # Image up is head up: a point above the target projects above the image centre (smaller v).
    K = Intrinsics.d405().scaled(W, H)
    uv, _ = project(head_to_camera(np.array([0.0, 0.0, 0.05]), T), K)
    assert uv[1] < K.cy


def test_project_inverts_the_pixel_rays():
    K = Intrinsics.d405().scaled(W, H)
    rays = pixel_rays(K)
    uv, z = project(rays * 0.3, K)
    cols, rows = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    np.testing.assert_allclose(uv[..., 0], cols, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], rows, atol=1e-9)
    np.testing.assert_allclose(z, 0.3)


def good_view(**changes) -> View:
    fields = dict(
        name="view_03",
        rgb=np.zeros((H, W, 3), np.uint8),
        depth=np.full((H, W), 0.3, np.float32),
        mask=np.zeros((H, W), bool),
        intrinsics=Intrinsics.d405().scaled(W, H),
        T_head_cam=look_at([0.3, 0, 0], [0, 0, 0]),
    )
    fields["mask"][10:20, 10:20] = True
    fields.update(changes)
    return View(**fields)


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(mask=np.zeros((H, W), bool)), "no hair in the mask"),
        (dict(depth=np.zeros((H, W), np.float32)), "no valid measurement"),
        (dict(depth=np.full((H, W), np.nan, np.float32)), "no valid measurement"),
        (dict(intrinsics=Intrinsics.d405().scaled(128, 96)), "intrinsics are for 128 x 96 px but the image is 64 x 48"),
        (dict(T_head_cam=np.diag([1.0, 1.0, 2.0, 1.0])), "not a rigid transform"),
        (dict(T_head_cam=np.diag([1.0, -1.0, 1.0, 1.0])), "det R = -1"),
        (dict(depth=np.zeros((H, W + 1), np.float32)), "depth is"),
    ],
)
def test_bad_views_raise_one_line_errors_naming_the_view(changes, message):
    with pytest.raises(ViewError, match=re.escape(message)) as info:
        good_view(**changes).validate()
    text = str(info.value)
    assert text.startswith("view 'view_03': ") and "\n" not in text


def test_a_good_view_validates():
    view = good_view()
    assert view.validate() is view
