"""Pictures: what the views show where, the difference colours, and the `hairbot show` command."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest

from hairbot.commands import show
from hairbot.errors import HairbotError, HairFileError
from hairbot.state import GridConfig, HairState, voxelize_strands
from hairbot.stroke import Stroke
from hairbot.viz import (
    LEGEND_BACKGROUND,
    ONLY_A,
    ONLY_B,
    SAME_GREY,
    TURNED,
    VIEWS,
    render_comparison,
    render_motion,
    render_state,
    save_png,
)

GRID = GridConfig()


def blob(x: float, direction=(0.0, 0.0, 1.0)) -> HairState:
    """A 3 x 3 x 12 block of voxels at head-frame x (in front of the face, y = 0.12), one orientation."""
    occ = np.zeros(GRID.shape, dtype=bool)
    ori = np.zeros(GRID.shape + (3,), dtype=np.float32)
    i = int((x - GRID.origin_m[0]) / GRID.voxel_m)
    j = int((0.12 - GRID.origin_m[1]) / GRID.voxel_m)
    k = int((0.0 - GRID.origin_m[2]) / GRID.voxel_m)
    occ[i - 1 : i + 2, j - 1 : j + 2, k : k + 12] = True
    d = np.asarray(direction, dtype=np.float32)
    ori[occ] = d / np.linalg.norm(d)
    return HairState(occupancy=occ, orientation=ori, grid=GRID)


def coloured_columns(image: np.ndarray, channel: int) -> np.ndarray:
    """Image columns where some pixel is strongly coloured in `channel` (and weak in the others)."""
    c = image.astype(int)
    others = [i for i in range(3) if i != channel]
    strong = (c[..., channel] > 150) & (c[..., others] < 90).all(-1)
    return np.flatnonzero(strong.any(axis=0))


def test_views_put_the_subjects_right_on_the_viewers_left_from_the_front():
    image = render_state(blob(0.08), views=("front",), scale=2, head=False)  # +x: the subject's right
    cols = coloured_columns(image, 2)  # blue: the blob runs along z
    assert len(cols) and cols.max() < image.shape[1] / 2
    back = render_state(blob(0.08), views=("back",), scale=2, head=False)
    cols = coloured_columns(back, 2)
    assert len(cols) and cols.min() > back.shape[1] / 2
    red = render_state(blob(0.08, (1.0, 0.0, 0.0)), views=("front",), scale=2, head=False)
    assert len(coloured_columns(red, 0)) and not len(coloured_columns(red, 2))


def test_head_hides_hair_behind_it():
    behind = blob(0.0)
    occ = np.roll(behind.occupancy, -50, axis=1)  # move the blob from y = 0.12 to y = -0.13, behind the head
    ori = np.roll(behind.orientation, -50, axis=1)
    state = HairState(occupancy=occ, orientation=ori, grid=GRID)
    assert not len(coloured_columns(render_state(state, views=("front",), scale=2), 2))
    assert len(coloured_columns(render_state(state, views=("back",), scale=2), 2))


def test_comparison_colours_what_differs():
    a, b = blob(-0.05), blob(0.05)
    image = render_comparison(a, a, views=("front",), scale=2, head=False, legend=False)
    assert not (image == ONLY_A).all(-1).any() and not (image == ONLY_B).all(-1).any()
    image = render_comparison(a, b, views=("front",), scale=2, head=False, legend=False)
    diff = image[:, 2 * image.shape[1] // 3 :]
    assert (np.abs(diff.astype(int) - ONLY_A).sum(-1) < 40).any()
    assert (np.abs(diff.astype(int) - ONLY_B).sum(-1) < 40).any()


def test_comparison_has_a_legend_of_its_colours():
    """The difference colours are explained under the panels: swatches of only-A, only-B and the grey -> yellow
    ramp of the orientation change, with text, on the figure's dark background."""
    a = blob(-0.05)
    titles = ("before", "after")
    plain = render_comparison(a, a, views=("front",), scale=2, head=False, titles=titles, legend=False)
    image = render_comparison(a, a, views=("front",), scale=2, head=False, titles=titles)
    assert image.shape[1] == plain.shape[1] and image.shape[0] > plain.shape[0]
    np.testing.assert_array_equal(image[: plain.shape[0]], plain)
    key = image[plain.shape[0] :].astype(int)
    for colour in (ONLY_A, ONLY_B, SAME_GREY, TURNED):
        assert (np.abs(key - colour).sum(-1) < 30).sum() > 40, colour  # a swatch (or the ramp's end), not a stray pixel
    text = (key > 200).all(-1) & ~(np.abs(key - TURNED).sum(-1) < 60)
    assert text.sum() > 100  # the labels (light text)
    assert (key == LEGEND_BACKGROUND).all(-1).mean() > 0.5


def test_show_views_match_the_renderer():
    """`hairbot show` names the views itself (its parser imports no renderer): they must be viz's."""
    assert set(show.VIEW_NAMES) == set(VIEWS) and set(show.DEFAULT_VIEWS) <= set(VIEWS)


def test_motion_render_marks_the_tool_path(tmp_path):
    state = blob(0.0)
    stroke = Stroke.from_tips(np.array([[-0.05, 0.12, 0.05], [0.05, 0.12, 0.0]]), np.tile([0.0, 1.0, 0.0], (2, 1)))
    plain = render_state(state, views=("front",), scale=2)
    image = render_motion(state, stroke, views=("front",), scale=2)
    assert image.shape == plain.shape and (image != plain).any(-1).mean() > 0.01
    path = save_png(tmp_path / "m.png", image)
    np.testing.assert_array_equal(cv2.imread(str(path))[..., ::-1], image)


def _show(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    show.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["show", *argv])
    return args.func(args)


def test_show_command_renders_states_strands_strokes_and_comparisons(tmp_path):
    rng = np.random.default_rng(0)
    roots = rng.uniform(-0.05, 0.05, size=(40, 1, 3)) + [0.0, 0.0, 0.1]
    strands = (roots + np.linspace(0, -0.15, 20)[None, :, None] * [0.0, 0.0, 1.0]).astype(np.float32)
    np.savez(tmp_path / "strands.npz", positions=strands)
    state = voxelize_strands(strands)
    HairState.stack([state, state]).save(tmp_path / "states.npz")
    Stroke.from_tips(np.array([[0.0, 0.1, 0.05], [0.0, 0.1, -0.05]]), np.tile([0.0, 1.0, 0.0], (2, 1))).save(
        tmp_path / "stroke.json"
    )
    assert _show([str(tmp_path / "strands.npz")]) == 0
    assert (tmp_path / "strands.png").exists()
    for extra in ([], ["--stroke", str(tmp_path / "stroke.json")], ["--compare", str(tmp_path / "strands.npz")]):
        out = tmp_path / f"out{len(extra)}{extra[:1]}.png"
        assert (
            _show([str(tmp_path / "states.npz"), "--index", "1", "--views", "front,right", "--out", str(out), *extra])
            == 0
        )
        assert cv2.imread(str(out)).shape[0] > 50
    np.savez(tmp_path / "junk.npz", something=np.zeros(3))
    with pytest.raises(HairFileError, match="positions"):
        _show([str(tmp_path / "junk.npz")])
    with pytest.raises(HairbotError, match="unknown view"):
        _show([str(tmp_path / "strands.npz"), "--views", "top"])
