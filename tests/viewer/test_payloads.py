"""The data each layer sends: counts, ranges and colours, without a browser."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.viewer.colors import (
    HAIR_RAMP,
    depth_colors,
    displacement_colors,
    is_hair_color,
    linear_rgb,
    orientation_colors,
    ramp,
)
from hairbot.viewer.hair import strand_segments
from hairbot.viewer.keepout import eye_spheres, keepout_edges
from hairbot.viewer.payloads import Segments
from hairbot.viewer.tool import PATH_END, PATH_START, TOOL_COLOR, stroke_path, tool_at
from tests.viewer.helpers import hair, moved, stroke


def test_ramp_ends_and_clipping():
    colors = ramp(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]), 0.0, 1.0)
    np.testing.assert_array_equal(colors[0], HAIR_RAMP[0])
    np.testing.assert_array_equal(colors[1], HAIR_RAMP[0])
    np.testing.assert_array_equal(colors[3], HAIR_RAMP[-1])
    np.testing.assert_array_equal(colors[4], HAIR_RAMP[-1])
    assert colors.dtype == np.uint8


def test_hair_colors_are_in_the_hair_range_and_scene_colors_are_not():
    assert is_hair_color(ramp(np.linspace(0, 1, 200), 0, 1)).all()
    from hairbot.viewer.scene_geometry import SceneGeometry

    scene = SceneGeometry()
    big = [m for m in scene.meshes if len(m.faces) > 50 and "comb" not in m.name]  # the comb is orange, small
    assert big
    for mesh in big:
        for shade in (0.4, 0.7, 1.0):  # lit darker or brighter
            rgb = np.round(np.asarray(mesh.color) * shade).astype(np.uint8)
            assert not is_hair_color(rgb), f"{mesh.name} {mesh.color} at {shade} reads as hair"
    for background in ((255, 255, 255), (0, 0, 0), (200, 200, 200)):
        assert not is_hair_color(np.array(background, np.uint8))


def test_linear_rgb_fixes_ends_and_darkens_mid_tones():
    c = np.array([[0, 0, 0], [255, 255, 255], [128, 128, 128]], np.uint8)
    out = linear_rgb(c)
    np.testing.assert_array_equal(out[:2], c[:2])
    assert (out[2] < 128).all() and (out[2] > 40).all()


def test_orientation_colors_ignore_the_sign():
    d = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.6, -0.8, 0.0]])
    np.testing.assert_array_equal(orientation_colors(d), orientation_colors(-d))
    assert orientation_colors(d)[0].argmax() == 0 and orientation_colors(d)[1].argmax() == 1


def test_strand_segments_count_and_endpoints():
    h = hair()
    s, n = h.shape[:2]
    seg = strand_segments(h, "depth")
    assert len(seg) == s * (n - 1) and seg.points.shape == (s * (n - 1), 2, 3) and seg.colors.dtype == np.uint8
    np.testing.assert_allclose(seg.points[0, 0], h[0, 0], atol=1e-7)
    np.testing.assert_allclose(seg.points[0, 1], h[0, 1], atol=1e-7)
    np.testing.assert_allclose(seg.points[n - 2, 1], h[0, -1], atol=1e-7)  # strand 0's last segment
    np.testing.assert_allclose(seg.points[n - 1, 0], h[1, 0], atol=1e-7)  # strand 1 starts
    np.testing.assert_array_equal(seg.colors[0, 0], depth_colors(h[0, 0]))
    assert is_hair_color(seg.colors).all()


def test_displacement_colouring_is_dark_where_still_and_light_where_moved():
    h = hair()
    f = moved(h)
    seg = strand_segments(f, "displacement", reference=h)
    colors = seg.colors.reshape(h.shape[0], h.shape[1] - 1, 2, 3)
    still = h[:, 0, 0] <= 0.0
    np.testing.assert_array_equal(colors[still], np.broadcast_to(HAIR_RAMP[0].astype(np.uint8), colors[still].shape))
    tip = colors[~still][:, -1, 1].astype(int).sum(-1)  # the 1 cm moved tips: half way up the ramp
    assert (tip > HAIR_RAMP[0].sum() + 100).all()
    np.testing.assert_array_equal(displacement_colors(h, h), np.broadcast_to(HAIR_RAMP[0], h.shape).astype(np.uint8))
    # without a reference everything is still
    assert (strand_segments(f, "displacement").colors == HAIR_RAMP[0].astype(np.uint8)).all()


@pytest.mark.parametrize(
    ("positions", "kwargs", "match"),
    [
        (np.zeros((3, 1, 3)), {}, r"\[S, N >= 2, 3\]"),
        (np.zeros((3, 4)), {}, r"\[S, N >= 2, 3\]"),
        (np.full((2, 3, 3), np.nan), {}, "non-finite"),
        (np.zeros((2, 3, 3)), {"color_by": "rainbow"}, "color_by"),
        (np.zeros((2, 3, 3)), {"color_by": "displacement", "reference": np.zeros((2, 4, 3))}, "reference"),
    ],
)
def test_strand_segments_rejects_bad_input(positions, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        strand_segments(positions, **kwargs)


def test_stroke_path_and_comb():
    st = stroke()
    path = stroke_path(st)
    assert len(path) == len(st.tips) - 1
    np.testing.assert_array_equal(path.colors[0, 0], PATH_START)
    np.testing.assert_array_equal(path.colors[-1, 1], PATH_END)
    np.testing.assert_allclose(path.points[-1, 1], st.tips[-1], atol=1e-6)
    comb = tool_at(st, 10.0)  # past the end: the last pose
    assert len(comb) == 1 and (comb.colors == TOOL_COLOR).all()
    np.testing.assert_allclose(comb.points[0, 0], st.tips[-1], atol=1e-6)
    assert np.linalg.norm(comb.points[0, 1] - comb.points[0, 0]) == pytest.approx(0.16, abs=1e-6)


def test_keepout_zones():
    from hairbot.head import EYE_RADIUS
    from hairbot.robot.safety import SafetyConfig

    spheres = eye_spheres(SafetyConfig(eye_margin_m=0.01))
    assert len(spheres) == 2 and all(s.radius_m == pytest.approx(EYE_RADIUS + 0.01) for s in spheres)
    assert spheres[0].center[1] > 0.05  # in front of the face (+y)
    edges = keepout_edges()
    assert len(edges) == 24  # two boxes
    lengths = np.linalg.norm(edges.points[:, 1] - edges.points[:, 0], axis=-1)
    assert (lengths > 0).all()


def test_segments_join_and_polyline():
    empty = Segments.join([])
    assert len(empty) == 0 and empty.points.shape == (0, 2, 3)
    line = Segments.polyline(np.zeros((4, 3)), np.array([1, 2, 3]))
    assert len(line) == 3 and (line.colors == [1, 2, 3]).all()
    with pytest.raises(ConfigError, match="colors"):
        Segments(np.zeros((2, 2, 3)), np.zeros((3, 2, 3)))


def test_camera_frusta():
    from hairbot.perception.cameras import Intrinsics, look_at
    from hairbot.viewer.frusta import capture_frusta, frustum_segments

    intrinsics = Intrinsics(width=40, height=20, fx=20.0, fy=20.0, cx=20.0, cy=10.0)
    T = look_at(np.array([0.0, 0.3, 0.0]), np.zeros(3))  # in front of the face, looking back at the head
    seg = frustum_segments(T, intrinsics, depth_m=0.1)
    assert len(seg) == 11
    np.testing.assert_allclose(seg.points[:4, 0], np.broadcast_to(T[:3, 3], (4, 3)), atol=1e-12)  # the apex
    corners = seg.points[:4, 1]
    assert np.allclose(corners[:, 1], 0.2, atol=1e-6)  # the image plane 0.1 m toward the head
    assert np.ptp(corners[:, 0]) == pytest.approx(0.2, abs=1e-6)  # width: 40 px at f = 20 px, 0.1 m away
    assert np.ptp(corners[:, 2]) == pytest.approx(0.1, abs=1e-6)
    assert seg.points[8:, :, 2].max() > corners[:, 2].max()  # the "up" triangle sits above the image (+z)
    assert len(capture_frusta()) % 11 == 0 and len(capture_frusta()) > 0


def test_strand_segments_thin_to_a_limit_by_whole_strands():
    h = hair()  # 60 x 12: 660 segments
    seg = strand_segments(h, "depth", max_segments=200)
    assert len(seg) <= 200 and len(seg) % (h.shape[1] - 1) == 0
    np.testing.assert_allclose(seg.points[0, 0], h[0, 0], atol=1e-7)
    assert len(strand_segments(h, "depth", max_segments=10_000)) == 660
