"""Procedural hairstyles: determinism, roots on the scalp, strands outside the head and off the face, the
splits, and that each style's parameters do what they say (curls curl, long is long, parts part, ...)."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.cli import main
from hairbot.errors import ConfigError
from hairbot.hair.procedural import (
    PONYTAIL_TIE_Y,
    HairstyleConfig,
    clearance,
    generate_hairstyle,
    in_face_guard,
)
from hairbot.hair.strands import Strands
from hairbot.hair.styles import (
    STYLE_NAMES,
    TRAIN_STYLES,
    UNSEEN_STYLES,
    make_hairstyle,
    style_config,
    style_split,
)
from hairbot.head import EYE_CENTERS, EYE_RADIUS, HeadRegion, default_head, head_regions

SMALL = dict(num_strands=150, num_vertices=48)


@pytest.fixture(scope="module")
def small_styles() -> dict[str, Strands]:
    return {name: make_hairstyle(name, **SMALL, seed=1) for name in STYLE_NAMES}


@pytest.fixture(scope="module")
def fine_styles() -> dict[str, Strands]:
    """A few styles at full vertex count, where curls are drawn at their preset pitch."""
    names = ("long_straight_middle", "long_straight_side", "curly_long", "curly_bob", "tight_curls", "wavy_medium")
    return {n: make_hairstyle(n, num_strands=200, num_vertices=100) for n in names}


def arc_lengths(s: Strands) -> np.ndarray:
    """[S, N] arc length of every vertex from its root, m."""
    seg = s.segment_lengths().astype(np.float64)
    return np.concatenate([np.zeros((s.num_strands, 1)), np.cumsum(seg, axis=1)], axis=1)


# ---------------------------------------------------------------------------------------------------------
def test_seeded_determinism():
    a = make_hairstyle("wavy_medium", **SMALL, seed=4)
    b = make_hairstyle("wavy_medium", **SMALL, seed=4)
    c = make_hairstyle("wavy_medium", **SMALL, seed=5)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert np.abs(a.positions - c.positions).max() > 0.01


def test_splits_are_fixed_disjoint_and_complete():
    assert len(TRAIN_STYLES) == 10 and len(UNSEEN_STYLES) == 7
    assert not set(TRAIN_STYLES) & set(UNSEEN_STYLES)
    assert STYLE_NAMES == TRAIN_STYLES + UNSEEN_STYLES and len(set(STYLE_NAMES)) == 17
    assert {style_split(n) for n in TRAIN_STYLES} == {"train"} and {style_split(n) for n in UNSEEN_STYLES} == {"unseen"}


def test_unknown_style_lists_the_valid_names():
    with pytest.raises(ConfigError, match="unknown hairstyle 'mullet'; valid names: long_straight_middle, ") as info:
        style_config("mullet")
    assert all(name in str(info.value) for name in STYLE_NAMES)


@pytest.mark.parametrize("name", STYLE_NAMES)
def test_every_preset_is_rooted_on_the_scalp_and_stays_outside_the_head(small_styles, name):
    s = small_styles[name]
    cfg = style_config(name, **SMALL)
    assert s.positions.shape == (150, 48, 3) and s.style == name and 10 <= s.twist_gap <= 30
    assert np.all(head_regions(s.roots) == HeadRegion.SCALP)
    head = default_head()
    assert np.abs(head.sdf(s.roots)).max() < 1e-4  # roots on the skin the solver sees
    sdf = head.sdf(s.positions[:, 1:].reshape(-1, 3)).reshape(s.num_strands, -1)
    assert sdf.min() > 0.0
    assert np.all(sdf >= clearance(arc_lengths(s)[:, 1:], cfg.standoff) - 1e-6)
    far = arc_lengths(s)[:, 1:] > 0.01
    assert sdf[far].min() >= cfg.standoff - 1e-6  # past the first centimetre: the full stand-off


@pytest.mark.parametrize("name", STYLE_NAMES)
def test_no_preset_covers_the_eyes(small_styles, name):
    p = small_styles[name].positions.reshape(-1, 3)
    assert not in_face_guard(p).any()
    for eye in EYE_CENTERS:
        assert np.linalg.norm(p - eye, axis=1).min() > EYE_RADIUS + 0.006


@pytest.mark.parametrize("name", STYLE_NAMES)
def test_presets_have_near_uniform_rest_lengths(small_styles, name):
    seg = small_styles[name].segment_lengths()
    ratio = seg.max(axis=1) / seg.min(axis=1)
    assert np.median(ratio) < 1.005 and ratio.max() < 1.15


def test_curly_styles_curve_more_than_straight_ones(fine_styles, small_styles):
    def mean_curvature(s: Strands) -> float:
        return float(s.curvatures().mean())

    straight = max(mean_curvature(fine_styles[n]) for n in ("long_straight_middle", "long_straight_side"))
    for curly in ("curly_long", "curly_bob", "tight_curls"):
        assert mean_curvature(fine_styles[curly]) > 5 * straight
    assert mean_curvature(fine_styles["tight_curls"]) > mean_curvature(fine_styles["curly_long"])
    assert mean_curvature(fine_styles["wavy_medium"]) > 3 * straight
    # At 48 vertices the curls are drawn coarser (longer pitch) but still stand out.
    small_straight = mean_curvature(small_styles["long_straight_middle"])
    assert mean_curvature(small_styles["curly_long"]) > 3 * small_straight


def test_long_styles_are_longer_than_short_ones(small_styles):
    mean = {n: float(s.lengths().mean()) for n, s in small_styles.items()}
    assert mean["long_straight_middle"] > 4 * mean["short_crop"]
    assert mean["long_straight_middle"] > 1.5 * mean["medium_side_part"] > 1.5 * mean["short_crop"]
    assert 0.3 < mean["long_straight_middle"] < 0.45 and 0.04 < mean["short_crop"] < 0.08


def test_side_part_sends_each_side_its_own_way():
    cfg = style_config("long_straight_side", num_strands=300, num_vertices=32)
    s = generate_hairstyle(cfg)
    top = s.roots[:, 2] > 0.09  # roots on top of the head, where the part decides the direction
    side = np.sign(s.roots[:, 0] - cfg.part_x)
    drift = s.positions[:, 10, 0] - s.roots[:, 0]  # 10 segments (~11 cm) down the strand
    agree = np.sign(drift[top]) == side[top]
    assert agree.mean() > 0.9


def test_middle_part_is_mirror_symmetric_on_average():
    s = make_hairstyle("long_straight_middle", num_strands=400, num_vertices=32)
    tips = s.positions[:, -1]
    assert abs(tips[:, 0].mean()) < 0.01
    assert abs((tips[:, 0] > 0).mean() - 0.5) < 0.1


def test_fringe_hangs_over_the_forehead_and_stops_at_the_brows(small_styles):
    def forehead_hair(s: Strands) -> int:
        p = s.positions.reshape(-1, 3)
        return int(((p[:, 1] > 0.07) & (p[:, 2] > 0.036) & (p[:, 2] < 0.06) & (np.abs(p[:, 0]) < 0.035)).sum())

    assert forehead_hair(small_styles["bob_fringe"]) > 5 * max(forehead_hair(small_styles["long_straight_side"]), 1)
    fringe = small_styles["long_blunt_fringe"].positions.reshape(-1, 3)
    in_front = (fringe[:, 1] > 0.06) & (np.abs(fringe[:, 0]) < 0.03)
    assert fringe[in_front, 2].min() > 0.036  # the brow line


def test_ponytail_gathers_at_the_tie(small_styles):
    s = small_styles["ponytail"]
    tie = np.array([0.0, PONYTAIL_TIE_Y, style_config("ponytail").ponytail_height])
    closest = np.linalg.norm(s.positions - tie, axis=-1).min(axis=1)
    assert (closest < 0.025).mean() > 0.95
    tips = s.positions[:, -1]
    assert np.linalg.norm(tips[:, :2] - tips[:, :2].mean(axis=0), axis=1).max() < 0.08  # one tail, not a curtain


def test_layering_makes_the_crown_shorter(small_styles):
    s = small_styles["layered_shoulder"]
    crown, nape = s.roots[:, 2] > 0.09, s.roots[:, 2] < 0.0
    assert s.lengths()[crown].mean() < 0.7 * s.lengths()[nape].mean()


def test_cut_plane_ends_a_bob_at_the_chin(small_styles):
    s = small_styles["bob_fringe"]
    cut = style_config("bob_fringe").cut_height
    assert s.positions[..., 2].min() > cut - 0.006  # the cut, give or take the last step
    assert np.percentile(s.positions[:, -1, 2], 50) < cut + 0.03  # most strands reach it


def test_a_line_bob_is_longer_at_the_front(small_styles):
    tips = small_styles["a_line_bob"].positions[:, -1]
    front, back = tips[:, 1] > 0.02, tips[:, 1] < -0.04
    assert tips[front, 2].mean() < tips[back, 2].mean() - 0.02


def test_asymmetry_lengthens_one_side(small_styles):
    s = small_styles["asymmetric_long"]
    plus, minus = s.roots[:, 0] > 0.04, s.roots[:, 0] < -0.04
    assert s.lengths()[plus].mean() > 1.5 * s.lengths()[minus].mean()


def test_clumps_gather_tips(small_styles):
    def tip_spread(s: Strands) -> float:
        """Mean distance from each tip to its nearest other tip, m."""
        tips = s.positions[:, -1].astype(np.float64)
        d = np.linalg.norm(tips[:, None] - tips[None], axis=-1) + np.eye(len(tips))
        return float(d.min(axis=1).mean())

    clumped = generate_hairstyle(style_config("curly_long", **SMALL))
    cfg = style_config("curly_long", **SMALL)
    cfg.clumps, cfg.clump_strength = 0, 0.0
    loose = generate_hairstyle(cfg)
    assert tip_spread(clumped) < 0.7 * tip_spread(loose)


@pytest.mark.parametrize(
    "changes, words",
    [
        (dict(twist_gap=5), "twist_gap"),
        (dict(parting="side"), "side part needs |part_x|"),
        (dict(part_x=0.02), "part_x must be 0 unless parting='side'"),
        (dict(comb="back", parting="middle"), "parting must be 'none' unless comb is 'down'"),
        (dict(fringe_length=0.1), "fringe_length and fringe_coverage"),
        (dict(clumps=10), "clumps and clump_strength"),
        (dict(curl_radius=0.01, curl_pitch=0.01, num_vertices=32), "too fine for 32 vertices"),
        (dict(comb="sideways"), "comb must be one of"),
        (dict(length=2.0), "length must be a number in"),
        (dict(num_strands=0), "num_strands must be an int"),
    ],
)
def test_config_validation_says_what_is_wrong(changes, words):
    with pytest.raises(ConfigError) as info:
        generate_hairstyle(HairstyleConfig(**changes))
    assert words in str(info.value)


def test_style_config_adapts_curls_and_clumps_to_the_size():
    paper = style_config("curly_long")
    small = style_config("curly_long", num_strands=200, num_vertices=32)
    assert small.curl_pitch > paper.curl_pitch and small.curl_radius == paper.curl_radius
    assert small.curl_pitch >= small.finest_curl_pitch()
    assert small.clumps == round(paper.clumps * 200 / 2000)


def test_paper_scale_generation_gives_full_size_strands_outside_the_head():
    s = make_hairstyle("curly_long", num_strands=2000, num_vertices=100)
    assert s.positions.shape == (2000, 100, 3) and np.isfinite(s.positions).all()
    sdf = default_head().sdf(s.positions[:, 1:].reshape(-1, 3))
    assert sdf.min() >= -1e-6, f"a vertex {sdf.min():.2e} m inside the head"


def test_styles_command_lists_every_preset(capsys):
    assert main(["styles", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in STYLE_NAMES:
        line = next(row for row in lines if row.startswith(name + " "))
        assert style_split(name) in line
    assert any("twist_gap" in row for row in lines)
