"""Strands: validation, geometry, arc-length resampling, the paper's preprocessing, coverage-keeping downsampling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairbot.errors import HairbotError
from hairbot.hair.strands import (
    InvalidStrands,
    Strands,
    farthest_point_indices,
    menger_curvature,
    preprocess,
)
from hairbot.head import HeadRegion, default_head


def helix(t: np.ndarray, radius: float, pitch: float) -> np.ndarray:
    """Points of a helix around z at parameters t (rad); curvature r / (r^2 + c^2), c = pitch / 2 pi."""
    c = pitch / (2.0 * np.pi)
    return np.stack([radius * np.cos(t), radius * np.sin(t), c * t], axis=-1)


def helix_curvature(radius: float, pitch: float) -> float:
    c = pitch / (2.0 * np.pi)
    return radius / (radius**2 + c**2)


# ---------------------------------------------------------------------------------------------------------
# Validation.
@pytest.mark.parametrize(
    "positions, words",
    [
        (np.zeros((4, 3)), "[S, N, 3]"),
        (np.zeros((2, 5, 2)), "[S, N, 3]"),
        (np.zeros((0, 5, 3)), "at least one strand"),
        (np.zeros((2, 1, 3)), "at least 2 vertices"),
    ],
)
def test_wrong_shapes_raise(positions, words):
    with pytest.raises(InvalidStrands) as info:
        Strands(positions)
    assert words in str(info.value)
    assert isinstance(info.value, HairbotError)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_names_the_strand(bad):
    p = np.cumsum(np.ones((3, 4, 3)), axis=1) * 0.01
    p[2, 1, 0] = bad
    with pytest.raises(InvalidStrands, match="strand 2 has non-finite"):
        Strands(p)


def test_degenerate_segment_and_zero_length_strand_raise():
    p = np.cumsum(np.ones((3, 4, 3)), axis=1) * 0.01
    p[1, 2] = p[1, 1]
    with pytest.raises(InvalidStrands, match="strand 1 has a degenerate segment 1"):
        Strands(p)
    p[1] = p[1, 0]
    with pytest.raises(InvalidStrands, match="strand 1 has zero length"):
        Strands(p)


@pytest.mark.parametrize("gap", [0, -3, True, 2.5, "20"])
def test_bad_twist_gap_raises(gap):
    with pytest.raises(InvalidStrands, match="twist_gap"):
        Strands(np.cumsum(np.ones((1, 3, 3)), axis=1), twist_gap=gap)


def test_positions_become_float32_and_metadata_is_kept():
    s = Strands(np.cumsum(np.ones((2, 3, 3)), axis=1), style="x", twist_gap=np.int64(12))
    assert s.positions.dtype == np.float32 and s.positions.flags.c_contiguous
    assert (s.style, s.twist_gap, type(s.twist_gap)) == ("x", 12, int)


# ---------------------------------------------------------------------------------------------------------
# Geometry.
def test_lengths_tangents_bounds_of_a_known_polyline():
    p = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, -0.03], [0.04, 0.0, -0.03]]])  # 3 cm down, then 4 cm along x
    s = Strands(p)
    np.testing.assert_allclose(s.segment_lengths(), [[0.03, 0.04]], rtol=1e-6)
    np.testing.assert_allclose(s.lengths(), [0.07], rtol=1e-6)
    t = s.tangents()
    np.testing.assert_allclose(np.linalg.norm(t, axis=-1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(t[0, 0], [0, 0, -1], atol=1e-7)
    np.testing.assert_allclose(t[0, 1], np.array([0.04, 0, -0.03]) / 0.05, atol=1e-6)  # central difference
    np.testing.assert_allclose(s.bounds(), [[0, 0, -0.03], [0.04, 0, 0]], atol=1e-7)
    np.testing.assert_allclose(s.roots, p[:, 0])


def test_menger_curvature_is_exact_on_a_circle():
    t = np.sort(np.random.default_rng(0).uniform(0, 5, 40))  # uneven spacing on purpose
    circle = 0.02 * np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=-1)
    np.testing.assert_allclose(menger_curvature(circle), 50.0, rtol=1e-6)


# ---------------------------------------------------------------------------------------------------------
# Resampling.
def test_from_polylines_resamples_varying_lengths_keeping_arc_length_and_ends():
    lines = [helix(np.linspace(0, k, 20 + 13 * k), 0.01, 0.03) for k in range(1, 6)]
    lines[2] = np.insert(lines[2], 5, lines[2][5], axis=0)  # a repeated point is dropped, not an error
    s = Strands.from_polylines(lines, 50, style="h")
    assert s.positions.shape == (5, 50, 3) and s.style == "h"
    for i, line in enumerate(lines):
        arc = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
        assert abs(s.lengths()[i] - arc) / arc < 0.005
        np.testing.assert_allclose(s.positions[i, [0, -1]], line[[0, -1]], atol=1e-7)


def test_from_polylines_rejects_bad_polylines():
    good = np.cumsum(np.ones((4, 3)), axis=0)
    with pytest.raises(InvalidStrands, match="polyline 1 has zero length"):
        Strands.from_polylines([good, np.ones((5, 3))], 8)
    with pytest.raises(InvalidStrands, match=r"polyline 0 must be \[n, 3\]"):
        Strands.from_polylines([np.ones((5, 2))], 8)
    with pytest.raises(InvalidStrands, match="polyline 0 has non-finite"):
        Strands.from_polylines([np.full((5, 3), np.nan)], 8)
    with pytest.raises(InvalidStrands, match="vertex count"):
        Strands.from_polylines([good], 1)


def test_resample_keeps_arc_length_and_spaces_vertices_evenly_in_arc():
    t = np.linspace(0, 6 * np.pi, 600)
    s = Strands(helix(t, 0.01, 0.03)[None])
    arc = s.lengths()[0]
    r = s.resample(80)
    assert r.num_vertices == 80
    assert abs(r.lengths()[0] - arc) / arc < 0.005
    seg = r.segment_lengths()[0]
    assert seg.max() / seg.min() < 1.01  # smooth input: arc spacing gives near-equal chords
    np.testing.assert_allclose(r.positions[0, [0, -1]], s.positions[0, [0, -1]], atol=1e-7)


def test_preprocess_equalises_rest_lengths_and_keeps_a_helix_curvature():
    # Dense but very unevenly sampled helix (spacing grows 10x along it), 3 turns.
    radius, pitch = 0.01, 0.03
    t = np.linspace(0.1, 1.0, 3000) ** 2 * 6 * np.pi
    src = Strands(helix(t, radius, pitch)[None])
    out = preprocess(src, 100)
    seg = out.segment_lengths()[0]
    assert seg.max() / seg.min() < 1.01
    assert abs(out.lengths()[0] - src.lengths()[0]) / src.lengths()[0] < 0.005
    # Menger curvature of a helix sampled at equal chords d: exact value for the circumscribed circle.
    np.testing.assert_allclose(out.curvatures()[0], helix_curvature(radius, pitch), rtol=0.01)
    np.testing.assert_allclose(out.positions[0, [0, -1]], src.positions[0, [0, -1]], atol=1e-7)


def test_preprocess_keeps_a_varying_curvature_profile():
    # A helix whose radius grows from 4 to 16 mm: the curvature falls along the strand; after preprocessing
    # the profile against arc length must match the analytic one.
    t = np.linspace(0.0, 8 * np.pi, 4000)
    r = 0.004 + 0.012 * t / t[-1]
    c = 0.02 / (2 * np.pi)
    pts = np.stack([r * np.cos(t), r * np.sin(t), c * t], axis=-1)
    out = preprocess(Strands(pts[None]), 120)
    seg = out.segment_lengths()[0]
    assert seg.max() / seg.min() < 1.01
    dense_k = menger_curvature(pts)  # reference curvature along the dense input
    dense_arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])[1:-1]
    out_arc = np.concatenate([[0], np.cumsum(seg)])[1:-1]
    expected = np.interp(out_arc, dense_arc, dense_k)
    np.testing.assert_allclose(out.curvatures()[0], expected, rtol=0.02)
    assert out.curvatures()[0][:10].mean() > 2.0 * out.curvatures()[0][-10:].mean()  # 153 -> 60 1/m


def test_preprocess_on_already_uniform_strands_changes_nothing_much():
    t = np.linspace(0, 2 * np.pi, 100)
    s = Strands(helix(t, 0.01, 0.05)[None])
    np.testing.assert_allclose(preprocess(s, 100).positions, s.positions, atol=2e-6)


# ---------------------------------------------------------------------------------------------------------
# Downsampling.
def test_downsample_keeps_the_scalp_covered():
    rng = np.random.default_rng(0)
    roots, normals = default_head().sample_surface(10_000, rng, HeadRegion.SCALP)
    positions = np.stack([roots, roots + 0.01 * normals, roots + 0.02 * normals], axis=1)
    full = Strands(positions, style="s", twist_gap=20)
    kept = full.downsample(2000, seed=3)
    assert kept.num_strands == 2000 and (kept.style, kept.twist_gap) == ("s", 20)

    def covering_radius(subset: np.ndarray) -> float:
        """Largest distance from an original root to its nearest kept root, m."""
        return float(cKDTree(subset).query(roots)[0].max())

    fps = covering_radius(kept.roots.astype(np.float64))
    random_subset = roots[rng.choice(len(roots), 2000, replace=False)]
    # Every original root has a kept root within ~ the mean spacing of 2000 roots on ~0.035 m^2 of scalp.
    spacing = np.sqrt(0.035 / 2000)
    assert fps < 1.2 * spacing
    assert fps < 0.6 * covering_radius(random_subset)
    # Strands are kept whole and in their original order.
    idx = np.flatnonzero((full.roots[:, None] == kept.roots[None]).all(-1).any(1))
    np.testing.assert_array_equal(full.positions[idx], kept.positions)
    # Seeded: the same seed picks the same strands.
    np.testing.assert_array_equal(full.downsample(2000, seed=3).positions, kept.positions)


def test_farthest_point_sampling_spreads_points():
    pts = np.array([[0.0, 0, 0], [0.001, 0, 0], [1.0, 0, 0], [0.5, 0, 0]])
    chosen = farthest_point_indices(pts, 3, seed=np.random.default_rng(0))
    assert set(chosen.tolist()) >= {0, 2} or set(chosen.tolist()) >= {1, 2}
    assert 3 in chosen.tolist()


def test_downsample_rejects_bad_counts():
    s = Strands(np.cumsum(np.ones((5, 3, 3)), axis=1))
    for bad in (0, 6, 2.0, True):
        with pytest.raises(InvalidStrands, match="downsample count"):
            s.downsample(bad)
