"""The stroke sampler: seeded, along the scalp, kinds relative to the hair's flow, every stroke robot-checked."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from hairbot.data.strokes import (
    HairFlow,
    StrokeRejected,
    StrokeSampler,
    StrokeSamplerConfig,
    StrokeSamplingError,
    check_stroke,
)
from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.head import CRANIUM_CENTER, HeadRegion, default_head, head_regions
from hairbot.stroke import Stroke, ToolTrack

DT = 0.01
REASONS = ("unreachable", "timing", "too_slow")


@pytest.fixture(scope="module")
def hair() -> np.ndarray:
    return make_hairstyle("long_straight_middle", num_strands=120, num_vertices=16, seed=0).positions


@pytest.fixture(scope="module")
def sampled(hair):
    sampler = StrokeSampler(StrokeSamplerConfig(), hair, DT)
    rng = np.random.default_rng(7)
    return [sampler.sample(rng) for _ in range(8)]


def test_same_seed_same_strokes_and_another_seed_other_strokes(hair, sampled):
    sampler = StrokeSampler(StrokeSamplerConfig(), hair, DT)
    rng = np.random.default_rng(7)
    again = [sampler.sample(rng) for _ in range(3)]
    for a, b in zip(again, sampled):
        np.testing.assert_array_equal(a.tool_tips, b.tool_tips)
        assert a.params == b.params and a.rejections == b.rejections
    other = sampler.sample(np.random.default_rng(8))
    assert not np.array_equal(other.stroke.tips[:3], sampled[0].stroke.tips[:3])


def test_strokes_run_over_the_scalp_within_the_sampled_ranges(sampled):
    cfg = StrokeSamplerConfig()
    head = default_head()
    for s in sampled:
        p = s.params
        assert cfg.depth_m[0] <= p["depth_m"] <= cfg.depth_m[1]
        assert cfg.speed_m_s[0] <= p["speed_m_s"] <= cfg.speed_m_s[1]
        assert cfg.tilt_deg[0] <= p["tilt_deg"] <= cfg.tilt_deg[1]
        assert p["length_m"] <= cfg.length_m[1] * 1.3  # the path above the scalp is a little longer
        comb = s.stroke.tips[1:-1]
        height = head.sdf(comb)
        assert np.abs(height - p["depth_m"]).max() < 2e-3  # the tip rides `depth` above the scalp
        normals = head.sdf_gradient(comb)
        assert (head_regions(comb - normals * height[:, None]) == HeadRegion.SCALP).all()
        tilt = np.degrees(np.arccos(np.clip((s.stroke.axes[1:-1] * normals).sum(-1), -1, 1)))
        assert np.abs(tilt - p["tilt_deg"]).max() < 5.0  # normals here are taken above the surface
        # The tool track starts and ends on the stroke (the arm tracks it within 2 mm), sampled every dt.
        assert np.linalg.norm(s.tool_tips[0] - s.stroke.tips[0]) < 2e-3
        assert np.linalg.norm(s.tool_tips[-1] - s.stroke.tips[-1]) < 2e-3
        assert math.isclose(p["duration_s"], (len(s.tool_tips) - 1) * DT)
        assert np.allclose(np.linalg.norm(s.tool_axes, axis=1), 1.0)
        for r in s.rejections:
            assert r in REASONS or r.startswith(("region:", "safety:")), r


def test_the_tool_tracks_never_outrun_the_commanded_speed_nor_dip_below_the_commanded_height(sampled):
    head = default_head()
    for s in sampled:
        p = s.params
        speed = np.linalg.norm(np.diff(s.tool_tips, axis=0), axis=1) / DT  # m/s, step to step
        assert speed.max() <= 1.01 * p["speed_m_s"]  # the arm may only slow the stroke down
        assert speed.max() > 0.5 * p["speed_m_s"]  # and does not crawl through all of it
        height = head.sdf(s.tool_tips)  # m, tip centre above the head surface
        assert height.min() > p["depth_m"] - 2e-3  # within the 2 mm tracking tolerance of the commanded height


def test_arm_track_is_slower_than_the_commanded_stroke_but_follows_it(hair, sampled):
    kinematic = StrokeSampler(StrokeSamplerConfig(), hair, DT, tool_path="stroke")
    s = kinematic.sample(np.random.default_rng(7))
    arm = sampled[0]
    np.testing.assert_array_equal(s.stroke.tips, arm.stroke.tips)  # same candidate, same checks
    assert s.params["duration_s"] <= arm.params["duration_s"]
    assert math.isclose(s.params["duration_s"], math.ceil(s.stroke.duration_s / DT - 1e-9) * DT)
    # The arm follows the commanded path, corners included (it stops at the put-down and the lift-off).
    dense = s.stroke.at(np.linspace(0, s.stroke.duration_s, 2000))[0]
    gap = np.linalg.norm(arm.tool_tips[:, None] - dense[None], axis=-1).min(axis=1)
    assert np.median(gap) < 1e-3 and gap.max() < 3e-3


def test_the_arm_stops_at_a_scalp_stroke_corners_and_keeps_the_comb_attitude_along_it(sampled):
    from hairbot.robot.plan import stroke_corners

    head = default_head()
    for s in sampled[:3]:
        tips, axes = s.stroke.tips, s.stroke.axes
        # Cut at the put-down (pose 1) and the lift-off (pose T-2), where the path turns by ~90 degrees.
        assert stroke_corners(tips, math.radians(30.0)) == [0, 1, len(tips) - 2, len(tips) - 1]
        checked = check_stroke(s.stroke)
        rows = checked.segment("stroke")
        rest = np.abs(checked.trajectory.qd[rows]).max(axis=1) < 1e-9
        rest_tips = checked.tool_tip_head[rows][rest]
        for corner in (1, len(tips) - 2):
            assert np.linalg.norm(rest_tips - tips[corner], axis=1).min() < 1e-3
        # Smooth axes: the lean is carried along the path, so the axis turns no faster than the normal does,
        # and no pose-to-pose jitter survives the fit of the surface (third differences of the raw head normals
        # along these 3 mm steps reach 0.02-0.07).
        arc, normals = axes[1:-1], head.sdf_gradient(tips[1:-1], eps=0.01)
        turn = np.arccos(np.clip((arc[1:] * arc[:-1]).sum(-1), -1, 1))
        normal_turn = np.arccos(np.clip((normals[1:] * normals[:-1]).sum(-1), -1, 1))
        assert turn.sum() < 1.5 * normal_turn.sum() + math.radians(2.0)
        assert np.linalg.norm(np.diff(arc, 3, axis=0), axis=1).max() < 0.01


def test_kinds_follow_the_flow(hair):
    flow = HairFlow(hair, 0.02)
    head = default_head()
    point, normal = head.sample_surface(200, np.random.default_rng(0), HeadRegion.SCALP)
    side = (np.abs(point[:, 0]) > 0.05) & (point[:, 2] < 0.06)  # over the ears: straight hair falls down
    headings = [flow.heading(p, n)[0] for p, n in zip(point[side], normal[side])]
    assert len(headings) > 5 and all(h[2] < -0.5 for h in headings)

    cfg = StrokeSamplerConfig(tilt_deg=(0.0, 0.0), heading_jitter_deg=0.0)
    sampler = StrokeSampler(cfg, hair, DT, tool_path="stroke")
    rng = np.random.default_rng(3)
    seen = Counter()
    for _ in range(200):
        try:
            kind, stroke, p = sampler._candidate(rng)
        except StrokeRejected:
            continue
        start = np.asarray(p["start_m"])
        f, _ = flow.heading(start, head.sdf_gradient(start[None])[0])
        cos = float(np.dot(p["heading"], f))
        expected = {"clean": 1.0, "against": -1.0, "across": 0.0}.get(kind)
        if expected is not None:
            assert abs(cos - expected) < 1e-6, (kind, cos)
        seen[kind] += 1
        if p["cut_at_region_border"]:
            seen["cut"] += 1
        # The path leaves the start along the heading.
        step = stroke.tips[2] - stroke.tips[1]
        assert np.dot(step / np.linalg.norm(step), p["heading"]) > 0.8
    assert set(seen) >= {"clean", "against", "across", "random"}, seen
    assert seen["cut"] > 0  # cleaning strokes that reach the hairline stop there


def test_impossible_settings_fail_with_the_rejection_counts(hair):
    cfg = StrokeSamplerConfig(allowed_regions=("FACE",), max_attempts=5)
    with pytest.raises(StrokeSamplingError, match=r"in 5 candidates \(rejections: \{'region:"):
        StrokeSampler(cfg, hair, DT).sample(np.random.default_rng(0))


def test_unreachable_stroke_is_rejected_with_its_reason():
    far = Stroke(
        tips=np.array([[0.0, 2.0, 0.2], [0.0, 2.1, 0.2]]), axes=np.array([[0, 0, 1.0], [0, 0, 1.0]]), duration_s=1.0
    )
    with pytest.raises(StrokeRejected) as info:
        check_stroke(far)
    assert info.value.reason == "unreachable"
    inside = Stroke(
        tips=np.array([CRANIUM_CENTER, CRANIUM_CENTER + [0.0, 0.01, 0.0]]),
        axes=np.array([[0, 0, 1.0], [0, 0, 1.0]]),
        duration_s=1.0,
    )
    with pytest.raises(StrokeRejected):
        check_stroke(inside)


def test_config_errors_say_expected_and_got():
    with pytest.raises(
        ConfigError,
        match=r"StrokeSamplerConfig.speed_m_s: expected \(low, high\) with 0.001 <= low "
        r"<= high <= 0.15, got \(0.1, 0.3\)",
    ):
        StrokeSamplerConfig(speed_m_s=(0.1, 0.3)).validate()
    with pytest.raises(ConfigError, match="allowed_regions"):
        StrokeSamplerConfig(allowed_regions=("HAT",)).validate()


def test_a_tool_track_window_keeps_the_interpolation_and_clamps_to_its_ends():
    rng = np.random.default_rng(0)
    tips, axes = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    track = ToolTrack.per_step(tips, axes)
    part = track.window(7, 23.5)
    t = np.linspace(7.0, 23.5, 16)
    for got, want in zip(part.key_poses(16), track.at(t)):
        np.testing.assert_array_equal(got, want)
    tip, axis = part.at(np.array([0.0, 7.0, 12.0, 30.0]))
    np.testing.assert_array_equal(tip[[0, 2, 3]], [tips[7], tips[12], track.at(23.5)[0]])  # clamped; knots hit
    np.testing.assert_allclose(track.at(23.5)[0], 0.5 * (tips[23] + tips[24]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(axis[1], axes[7] / np.linalg.norm(axes[7]), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="t0 <= t1"):
        track.window(5, 4)
