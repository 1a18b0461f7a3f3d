"""Renders: hair lands where the camera says it should, the head hides what is behind it, views differ,
PNG round trip, the contact sheet command."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hairbot.cli import main
from hairbot.errors import ConfigError
from hairbot.hair.render import render_strands, render_views, save_png, tile
from hairbot.hair.styles import make_hairstyle

BACKGROUND = (250, 250, 250)
SIZE = (200, 250)


def vertical_strands(x: float, y: float, count: int = 5) -> np.ndarray:
    """[count, 21, 3] straight strands hanging from z = 0.1 to -0.3 at (x + small offsets, y)."""
    z = np.linspace(0.1, -0.3, 21)
    return np.stack([np.stack([np.full(21, x + 0.002 * k), np.full(21, y), z], -1) for k in range(count)])


def hair_columns(image: np.ndarray, row: int) -> np.ndarray:
    return np.flatnonzero(np.any(image[row] != BACKGROUND, axis=-1))


def test_hair_is_drawn_where_the_camera_puts_it():
    strands = vertical_strands(x=0.15, y=0.0)  # beside the head, on its +x side
    front = render_strands(strands, view="front", size=SIZE, head=False, background=BACKGROUND)
    back = render_strands(strands, view="back", size=SIZE, head=False, background=BACKGROUND)
    assert front.shape == (250, 200, 3) and front.dtype == np.uint8
    row = 125
    f, b = hair_columns(front, row), hair_columns(back, row)
    assert len(f) and len(b)
    # Right-handed cameras: looking at the face, +x is on the image's left; from behind, on its right.
    assert f.max() < 50 and b.min() > 150
    assert abs((f.mean() + b.mean()) / 2 - 100) < 2  # mirror images about the centre column
    # Nothing drawn elsewhere.
    assert not np.any(front[:, 60:] != BACKGROUND)


def test_side_and_top_views_put_the_face_where_documented():
    ahead = vertical_strands(x=0.0, y=0.15)  # in front of the face
    side = render_strands(ahead, view="side", size=SIZE, head=False, background=BACKGROUND)
    assert hair_columns(side, 125).min() > 150  # the face is on the right of the side view
    top = render_strands(ahead, view="top", size=(200, 200), head=False, background=BACKGROUND)
    rows = np.flatnonzero(np.any(top != BACKGROUND, axis=(1, 2)))
    assert rows.max() < 50  # and at the top of the top view


def test_the_head_hides_hair_behind_it():
    behind = vertical_strands(x=0.0, y=-0.14)  # straight behind the head
    hidden = render_strands(behind, view="front", size=SIZE, color_by=np.tile([[1.0, 0.0, 0.0]], (5, 1)))
    shown = render_strands(behind, view="front", size=SIZE, head=False, color_by=np.tile([[1.0, 0.0, 0.0]], (5, 1)))

    def red(img):
        return int(((img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)).sum())

    # Behind the skull (rows of the head) the strands vanish; below the neck they show again.
    assert red(shown) > 3 * red(hidden) > 0
    from_back = render_strands(behind, view="back", size=SIZE, color_by=np.tile([[1.0, 0.0, 0.0]], (5, 1)))
    assert red(from_back) > 0.9 * red(shown)


def test_head_is_drawn_and_hair_shows_on_it():
    hair = make_hairstyle("medium_side_part", num_strands=200, num_vertices=24)
    bare = render_strands(hair, view="front", size=SIZE)
    no_head = render_strands(hair, view="front", size=SIZE, head=False, background=BACKGROUND)
    assert np.any(bare != no_head)
    centre = bare[60:200, 80:120]
    assert np.any(np.all(centre != BACKGROUND, axis=-1))  # the face (skin) fills the middle


def test_views_differ_and_tile_with_labels():
    hair = make_hairstyle("ponytail", num_strands=200, num_vertices=24)
    images = {v: render_strands(hair, view=v, size=SIZE) for v in ("front", "side", "back", "top")}
    for a in images:
        for b in images:
            if a < b:
                assert np.mean(np.abs(images[a].astype(int) - images[b].astype(int))) > 5, (a, b)
    sheet = render_views(hair, views=("front", "side", "back"), size=SIZE, title="ponytail")
    assert sheet.shape == (250 + 24, 600, 3)
    np.testing.assert_array_equal(
        render_views(hair.positions, views=("side",), size=SIZE)[30:],
        render_views(hair, views=("side",), size=SIZE)[30:],
    )  # arrays work too
    grid = tile([sheet, sheet, sheet], columns=2, gap=4)
    assert grid.shape == (2 * 274 + 3 * 4, 2 * 600 + 3 * 4, 3)


@pytest.mark.parametrize("color_by", ["hair", "orientation", "root", "depth"])
def test_color_modes(color_by):
    hair = make_hairstyle("short_crop", num_strands=100, num_vertices=16)
    img = render_strands(hair, view="top", size=(120, 120), color_by=color_by)
    assert img.std() > 5


def test_orientation_colour_is_a_line_colour():
    down = vertical_strands(0.15, 0.0, count=1)
    up = down[:, ::-1].copy()
    black = (0, 0, 0)
    a = render_strands(down, view="front", size=SIZE, color_by="orientation", head=False, background=black)
    b = render_strands(up, view="front", size=SIZE, color_by="orientation", head=False, background=black)
    np.testing.assert_allclose(a, b, atol=3)  # v and -v are the same orientation (up to antialiasing)
    drawn = a[np.any(a != black, axis=-1)].astype(float)
    assert drawn[:, 2].sum() > 20 * (drawn[:, 0].sum() + drawn[:, 1].sum())  # vertical: blue (z) only


def test_bad_arguments_raise():
    hair = vertical_strands(0.1, 0.0)
    with pytest.raises(ConfigError, match="view must be one of"):
        render_strands(hair, view="below")
    with pytest.raises(ConfigError, match="color_by"):
        render_strands(hair, color_by="rainbow")
    with pytest.raises(ConfigError, match="per-strand colours"):
        render_strands(hair, color_by=np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"\[S, N>=2, 3\]"):
        render_strands(np.zeros((3, 3)))


def test_save_png_round_trip(tmp_path):
    img = np.zeros((20, 30, 3), np.uint8)
    img[..., 0] = 255  # pure red in RGB
    save_png(tmp_path / "sub" / "r.png", img)
    back = cv2.imread(str(tmp_path / "sub" / "r.png"))[..., ::-1]
    np.testing.assert_array_equal(back, img)
    with pytest.raises(ConfigError, match="RGB uint8"):
        save_png(tmp_path / "bad.png", img.astype(np.float32))


def test_styles_command_writes_a_contact_sheet(tmp_path):
    assert (
        main(
            [
                "styles",
                "--out",
                str(tmp_path),
                "--strands",
                "60",
                "--vertices",
                "16",
                "--only",
                "ponytail",
                "bob_fringe",
            ]
        )
        == 0
    )
    sheet = cv2.imread(str(tmp_path / "styles.png"))
    assert sheet is not None and sheet.shape[1] > 2 * 2 * 220  # two styles of two views side by side
