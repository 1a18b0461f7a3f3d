"""Metrics against brute-force references and hand-made cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from hairbot.metrics import (
    MetricError,
    MetricsConfig,
    cd_point,
    cd_point_batched,
    cd_strand,
    cd_strand_batched,
    err_ori,
    relative_error,
    segment_distances,
    summary,
)
from hairbot.state import SegmentConfig, Segments, distance_to_tool_path
from hairbot.stroke import Stroke
from tests import _reference_metrics as ref


def lattice(n: int = 6, spacing: float = 0.01) -> np.ndarray:
    g = np.arange(n) * spacing
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)


def random_polylines(rng: np.random.Generator, count: int, scale: float = 0.05) -> list[np.ndarray]:
    lines = []
    for _ in range(count):
        n = int(rng.integers(1, 7))  # one-vertex polylines (points) included
        start = rng.uniform(-scale, scale, 3)
        lines.append(start + np.cumsum(rng.normal(scale=0.006, size=(n, 3)), axis=0))
    return lines


def batched(polylines: list[np.ndarray]) -> Segments:
    """Polylines -> Segments with a batch of one [1, M, L, 3]."""
    s = Segments.from_polylines(polylines)
    return Segments(vertices=s.vertices[None], valid=s.valid[None])


# ---------------------------------------------------------------------------------------------------------
# CD_point.
def test_cd_point_known_answers():
    p = lattice()
    assert cd_point(p, p) == 0.0
    assert cd_point(p, p + [0.0, 0.002, 0.0]) == pytest.approx(0.002, abs=1e-12)  # shift below half the spacing
    # One extra far point in Q: Q -> P mean grows by its distance / |Q|, P -> Q unchanged.
    far = np.vstack([p, [[0.05, 0.0, 0.5]]])
    assert cd_point(p, far) == pytest.approx(0.5 * (0.45 / len(far)))


def test_cd_point_matches_reference_numpy_and_torch():
    rng = np.random.default_rng(0)
    pred, gt = rng.normal(size=(300, 3)) * 0.1, rng.normal(size=(250, 3)) * 0.1
    expected = ref.cd_point(pred, gt)
    assert cd_point(pred, gt) == pytest.approx(expected, rel=1e-12)
    assert cd_point(torch.tensor(pred, dtype=torch.float32), torch.tensor(gt, dtype=torch.float32)) == pytest.approx(
        expected, rel=1e-5
    )
    batch = rng.normal(size=(4, 300, 3)) * 0.1
    got = cd_point_batched(torch.tensor(batch), gt, chunk_bytes=1 << 16)  # small chunks: the chunked path
    np.testing.assert_allclose(got.numpy(), [ref.cd_point(b, gt) for b in batch], rtol=1e-12)


# ---------------------------------------------------------------------------------------------------------
# Err_ori.
def test_err_ori_known_answers():
    p = lattice(4)
    rng = np.random.default_rng(1)
    d = rng.normal(size=p.shape)
    assert err_ori(p, d, p, d) == pytest.approx(0.0, abs=1e-6)
    assert err_ori(p, -3.0 * d, p, d) == pytest.approx(0.0, abs=1e-6)  # lines: sign and length free
    perpendicular = np.cross(d, rng.normal(size=p.shape))
    assert err_ori(p, perpendicular, p, d) == pytest.approx(90.0)
    tilt = np.tile([1.0, 0, 0], (len(p), 1))
    at_30 = np.tile([np.cos(np.radians(30)), np.sin(np.radians(30)), 0.0], (len(p), 1))
    assert err_ori(p, at_30, p, tilt) == pytest.approx(30.0)
    # Predictions farther than max_dist from every ground-truth point are discarded.
    assert math.isnan(err_ori(p + [0, 0, 0.5], d, p, d))
    assert err_ori(p + [0, 0, 0.004], d, p, d, max_dist=0.005) == pytest.approx(0.0, abs=1e-6)
    assert math.isnan(err_ori(p + [0, 0, 0.004], d, p, d, max_dist=0.003))
    odd = (np.arange(len(p)) % 2 == 1)[:, None]
    moved = p + np.where(odd, 0.004, 0.0) * [0, 0, 1]  # odd points move out of reach, and turn 90 degrees
    assert err_ori(moved, np.where(odd, perpendicular, d), p, d, max_dist=0.003) == pytest.approx(0.0, abs=1e-6)


def test_err_ori_matches_reference():
    rng = np.random.default_rng(2)
    px, gx = rng.uniform(0, 0.1, size=(200, 3)), rng.uniform(0, 0.1, size=(150, 3))
    pd, gd = rng.normal(size=(200, 3)), rng.normal(size=(150, 3))
    for max_dist in (0.02, 0.008):
        expected = ref.err_ori(px, pd, gx, gd, max_dist)
        assert err_ori(px, pd, gx, gd, max_dist) == pytest.approx(expected, rel=1e-9)


# ---------------------------------------------------------------------------------------------------------
# CD_strand.
def test_point_to_segment_geometry():
    g = [np.array([[-1.0, 0, 0], [1.0, 0, 0]])]
    # A point above the middle of a segment: the perpendicular distance, not the distance to a vertex.
    assert cd_strand([np.array([[0.0, 1.0, 0]])], g) == pytest.approx(0.5 * (1.0 + np.sqrt(2.0)))
    # Beyond the end: the distance to the end point.
    assert cd_strand([np.array([[4.0, 0.0, 0]])], g) == pytest.approx(0.5 * (3.0 + 0.5 * (5.0 + 3.0)))
    # A polyline through the segment's interior: D(P, G) = 0 although no vertices coincide.
    p = [np.array([[-0.7, 0, 0], [0.3, 0, 0], [0.9, 0, 0]])]
    assert float(segment_distances(batched(p), batched(g))[0, 0]) == pytest.approx(0.0, abs=1e-15)
    # The corner of an L: distance to the nearest of its two segments.
    corner = [np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])]
    assert ref.directed_strand_distance(np.array([[0.5, 0.2, 0], [0.8, 0.5, 0]]), corner[0]) == pytest.approx(0.2)
    d = segment_distances(batched([np.array([[0.5, 0.2, 0], [0.8, 0.5, 0]])]), batched(corner))
    assert float(d[0, 0]) == pytest.approx(0.2)


def test_cd_strand_identical_and_shifted():
    rng = np.random.default_rng(3)
    lines = [
        np.stack([np.full(8, x), np.full(8, y), np.linspace(0, 0.04, 8)], 1)
        for x in np.arange(5) * 0.01
        for y in np.arange(5) * 0.01
    ]
    assert cd_strand(lines, lines) == 0.0
    shifted = [p + [0.003, 0, 0] for p in lines]  # perpendicular shift below half the spacing
    assert cd_strand(lines, shifted) == pytest.approx(0.003, rel=1e-12)
    along = [p + [0, 0, 0.002] for p in lines]  # shift along the strands: only the ends move off the lines
    assert cd_strand(lines, along) == pytest.approx(0.002 / 8, rel=1e-9)
    order = rng.permutation(len(lines))
    assert cd_strand([lines[i] for i in order], shifted) == pytest.approx(0.003, rel=1e-12)


@pytest.mark.parametrize("candidates", [1, 4, 32])
def test_cd_strand_matches_reference(candidates):
    rng = np.random.default_rng(4)
    pred, gt = random_polylines(rng, 30), random_polylines(rng, 25)
    expected = ref.cd_strand(pred, gt)
    p, g = batched(pred), batched(gt)
    got = cd_strand_batched(p, g, candidates=candidates)
    assert float(got[0]) == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(
        segment_distances(p, g, candidates=candidates)[0], ref.strand_min_distances(pred, gt), rtol=1e-12
    )
    assert cd_strand(pred, gt) == pytest.approx(expected, rel=1e-12)
    f32 = cd_strand(
        [torch.tensor(x, dtype=torch.float32) for x in pred], [torch.tensor(x, dtype=torch.float32) for x in gt]
    )
    assert f32 == pytest.approx(expected, rel=1e-4)


def test_cd_strand_batched_equals_per_item():
    rng = np.random.default_rng(5)
    gt = random_polylines(rng, 20)
    items = [random_polylines(rng, 20) for _ in range(3)]
    packed = [Segments.from_polylines(i) for i in items]
    length = max(s.vertices.shape[1] for s in packed)
    vertices = torch.zeros(3, 20, length, 3, dtype=torch.float64)
    valid = torch.zeros(3, 20, length, dtype=torch.bool)
    for b, s in enumerate(packed):
        vertices[b, :, : s.vertices.shape[1]] = s.vertices
        valid[b, :, : s.valid.shape[1]] = s.valid
    got = cd_strand_batched(Segments(vertices=vertices, valid=valid), Segments.from_polylines(gt), chunk_bytes=1 << 12)
    np.testing.assert_allclose(got.numpy(), [ref.cd_strand(i, gt) for i in items], rtol=1e-12)


def test_relative_error():
    rng = np.random.default_rng(6)
    goal, initial = random_polylines(rng, 10), random_polylines(rng, 10)
    assert relative_error(goal, goal, initial) == 0.0
    assert relative_error(initial, goal, initial) == pytest.approx(1.0)
    with pytest.raises(MetricError, match="already matches"):
        relative_error(initial, goal, goal)


# ---------------------------------------------------------------------------------------------------------
# Summary.
def test_summary_percentiles_and_near_region():
    rng = np.random.default_rng(7)
    gx = rng.uniform(-0.05, 0.05, size=(400, 3))
    gd = np.tile([0.0, 0.0, 1.0], (400, 1)) + rng.normal(scale=0.1, size=(400, 3))
    px = gx + rng.normal(scale=0.003, size=gx.shape)
    pd = gd + rng.normal(scale=0.3, size=gd.shape)
    stroke = Stroke(
        tips=np.array([[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0]]), axes=np.tile([0, -1.0, 0], (2, 1)), duration_s=1.0
    )
    config = MetricsConfig(near_radius_m=0.02, segments=SegmentConfig(num_seeds=40, point_radius_m=0.012))
    out = summary(px, pd, gx, gd, stroke=stroke, config=config)
    d_pg, d_gp = ref.nearest_distances(px, gx)
    cd = out["all"]["cd_point"]
    assert cd["mean"] == pytest.approx(ref.cd_point(px, gx), rel=1e-12)
    for p in (50, 75, 90, 95):
        assert cd[f"p{p}"] == pytest.approx(0.5 * (np.percentile(d_pg, p) + np.percentile(d_gp, p)), rel=1e-12)
    angles = ref.orientation_errors(px, pd, gx, gd)
    assert out["all"]["err_ori"]["mean"] == pytest.approx(angles.mean(), rel=1e-9)
    assert out["all"]["err_ori"]["p90"] == pytest.approx(np.percentile(angles, 90), rel=1e-9)
    assert 0 < out["all"]["cd_strand"]["p50"] <= out["all"]["cd_strand"]["p95"]
    # Near region: the points within 2 cm of the tool's swept plane (y in [-0.16, 0], |z| small).
    pk = distance_to_tool_path(px, stroke, config.near_poses) <= 0.02
    gk = distance_to_tool_path(gx, stroke, config.near_poses) <= 0.02
    near = out["near"]
    assert near["counts"]["pred_points"] == pk.sum() and near["counts"]["gt_points"] == gk.sum()
    assert 0 < pk.sum() < len(px)
    assert near["cd_point"]["mean"] == pytest.approx(ref.cd_point(px[pk], gx[gk]), rel=1e-12)
    assert 0 < near["counts"]["gt_segments"] < 40
    # A stroke far from the hair: an empty region reports NaN, not an error.
    away = Stroke(tips=stroke.tips + [0, 0, 1.0], axes=stroke.axes, duration_s=1.0)
    empty = summary(px, pd, gx, gd, stroke=away, config=config)["near"]
    assert empty["counts"]["pred_points"] == 0 and math.isnan(empty["cd_point"]["mean"])
    assert math.isnan(empty["cd_strand"]["p90"])


def test_metric_inputs_are_checked():
    with pytest.raises(MetricError, match=r"P, 3\]"):
        cd_point(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(MetricError, match="at least one"):
        cd_strand([], [np.zeros((2, 3))])
    with pytest.raises(Exception, match="near_radius_m"):
        MetricsConfig(near_radius_m=-1.0)


@pytest.mark.cuda
def test_cuda_matches_reference():
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA device")
    rng = np.random.default_rng(8)
    pred, gt = random_polylines(rng, 40), random_polylines(rng, 30)
    p = Segments.from_polylines(pred, device="cuda", dtype=torch.float32)
    g = Segments.from_polylines(gt, device="cuda", dtype=torch.float32)
    batch = Segments(vertices=p.vertices[None].expand(3, -1, -1, -1), valid=p.valid[None].expand(3, -1, -1))
    got = cd_strand_batched(batch, g)
    np.testing.assert_allclose(got.cpu().numpy(), ref.cd_strand(pred, gt), rtol=1e-4)
    px, gx = rng.normal(size=(3, 500, 3)) * 0.1, rng.normal(size=(400, 3)) * 0.1
    got = cd_point_batched(torch.tensor(px, dtype=torch.float32, device="cuda"), gx)
    np.testing.assert_allclose(got.cpu().numpy(), [ref.cd_point(x, gx) for x in px], rtol=1e-5)
