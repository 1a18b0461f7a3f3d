"""Rendered views of known strands, and lifting them back: known 3D lines come back with their directions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hairbot.perception.cameras import Intrinsics, head_to_camera, look_at, project
from hairbot.perception.exceptions import PerceptionError
from hairbot.perception.lifting import LiftConfig, lift, points_to_state
from hairbot.perception.orientation import OrientationEstimator, OrientationMap
from hairbot.perception.render import RenderConfig, render_view

W, H = 96, 72
K = Intrinsics.d405().scaled(W, H)
TARGET = np.array([0.0, 0.0, -0.35])  # below the neck: inside the state grid, clear of the head


def straight_lines(count: int = 6, seed: int = 0, length: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """`count` straight 8-vertex strands through points near TARGET with random directions: (positions [S, 8, 3],
    unit directions [S, 3])."""
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(count, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    centres = TARGET + rng.uniform(-0.02, 0.02, size=(count, 3))
    s = np.linspace(-0.5, 0.5, 8)[None, :, None] * length
    return centres[:, None] + s * dirs[:, None], dirs


def cameras(count: int) -> list[np.ndarray]:
    """Cameras 0.2 m from TARGET, spread over a 100-degree cone around the face direction."""
    poses = []
    for k in range(count):
        az = math.radians(-50 + 100 * k / max(count - 1, 1))
        el = math.radians(25 * (-1) ** k)
        eye = TARGET + 0.2 * np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
        poses.append(look_at(eye, TARGET))
    return poses


def line_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, 0, 1)))


def test_render_draws_a_strand_where_it_projects_with_its_angle():
    T = look_at(TARGET + [0, 0.2, 0], TARGET)
    strand = np.stack([TARGET + [-0.03, 0, 0.01], TARGET + [0.03, 0, -0.01]])[None]  # [1, 2, 3]
    r = render_view(strand, T, K, RenderConfig(fibres=1))
    view = r.view.validate()
    assert view.mask.sum() > 10
    uv, z = project(head_to_camera(strand[0], T), K)
    expected = math.atan2(uv[1, 1] - uv[0, 1], uv[1, 0] - uv[0, 0]) % math.pi
    got = r.angle[view.mask]
    assert np.abs(got - expected).max() < 1e-6
    np.testing.assert_allclose(view.depth[view.mask], 0.2, atol=0.003)
    assert (r.strand[view.mask] == 0).all() and (r.strand[~view.mask] == -1).all()


def test_hair_behind_the_head_is_hidden_and_skin_has_depth():
    T = look_at([0.0, 0.4, 0.0], [0.0, 0.0, 0.0])  # facing the face
    behind = np.stack([[-0.03, -0.2, 0.0], [0.03, -0.2, 0.0]])[None]
    r = render_view(behind, T, K)
    assert not r.view.mask.any()
    assert (r.view.depth > 0).mean() > 0.05  # the face fills part of the image


def test_depth_noise_adds_noise_and_holes():
    lines, _ = straight_lines()
    T = cameras(1)[0]
    clean = render_view(lines, T, K).view
    noisy = render_view(lines, T, K, RenderConfig(depth_noise=True, hole_fraction=0.05)).view
    both = (clean.depth > 0) & (noisy.depth > 0)
    assert 0 < np.abs(noisy.depth - clean.depth)[both].max() < 0.005
    assert (noisy.depth[clean.depth > 0] == 0).mean() > 0.02


@pytest.fixture(scope="module")
def rendered():
    lines, dirs = straight_lines()
    return [render_view(lines, T, K, name=f"view_{i}") for i, T in enumerate(cameras(4))], dirs


def nearest_line(points: np.ndarray, length: float = 0.05) -> np.ndarray:
    lines, _ = straight_lines(length=length)
    a, b = lines[:, 0], lines[:, -1]
    d = b - a
    t = np.clip(np.einsum("psk,sk->ps", points[:, None] - a[None], d) / np.sum(d * d, axis=1), 0, 1)
    dist = np.linalg.norm(points[:, None] - (a[None] + t[..., None] * d[None]), axis=-1)  # [P, S]
    return dist.argmin(1), dist.min(1)


def test_lifting_true_orientations_recovers_the_lines(rendered):
    views, dirs = rendered
    maps = [OrientationMap(angle=r.angle, confidence=r.view.mask.astype(np.float32)) for r in views]
    result = lift([r.view.validate() for r in views], maps, LiftConfig(stride=1))
    points = result.points
    assert result.counts["kept"] > 100
    which, dist = nearest_line(points.xyz.astype(np.float64))
    assert np.percentile(dist, 90) < 0.003  # on the lines (the wisp is 2 mm wide)
    err = line_angle_deg(points.dirs, dirs[which])
    assert np.median(err) < 2.0 and np.percentile(err, 90) < 5.0
    assert (points.views >= 2).all()


def test_lifting_estimated_orientations_within_a_few_degrees():
    lines, dirs = straight_lines(length=0.08)
    big = Intrinsics.d405().scaled(2 * W, 2 * H)  # the filters need lines longer than their 17 px
    views = [render_view(lines, T, big).view for T in cameras(4)]
    estimator = OrientationEstimator()
    maps = [estimator.estimate(v.rgb, v.mask) for v in views]
    points = lift(views, maps).points
    which, _ = nearest_line(points.xyz.astype(np.float64), length=0.08)
    err = line_angle_deg(points.dirs, dirs[which])
    assert len(err) > 50 and np.median(err) < 8.0  # 2D errors (median ~3 deg here) grow in 3D with the view geometry


def test_a_view_with_wrong_orientations_is_rejected_per_point(rendered):
    views, dirs = rendered
    rng = np.random.default_rng(1)
    maps = [OrientationMap(angle=r.angle, confidence=r.view.mask.astype(np.float32)) for r in views]
    maps[1] = OrientationMap(angle=rng.uniform(0, math.pi, maps[1].angle.shape), confidence=maps[1].confidence)
    points = lift([r.view for r in views], maps, LiftConfig(min_views=2)).points
    which, _ = nearest_line(points.xyz.astype(np.float64))
    err = line_angle_deg(points.dirs, dirs[which])
    assert np.median(err) < 3.0


def test_state_from_points_and_too_few_views(rendered):
    views, _ = rendered
    maps = [OrientationMap(angle=r.angle, confidence=r.view.mask.astype(np.float32)) for r in views]
    state = points_to_state(lift([r.view for r in views], maps).points)
    assert state.occupancy.sum() > 10
    with pytest.raises(PerceptionError, match="at least 2 usable views"):
        lift([views[0].view], maps[:1])


def test_views_that_see_through_the_points_reject_them(rendered):
    """Two views that see a wall 1 m away where the lines should be: free space contradicts every point."""
    views, _ = rendered
    maps = [OrientationMap(angle=r.angle, confidence=r.view.mask.astype(np.float32)) for r in views]
    base = lift([r.view for r in views], maps, LiftConfig(stride=1)).counts
    assert base["free_space"] == 0
    walls, wall_maps = [], []
    for r, m in zip(views[:2], maps[:2]):
        v = r.view
        walls.append(v.__class__(**{**v.__dict__, "name": v.name + "_wall", "depth": np.ones_like(v.depth)}))
        wall_maps.append(m)
    counts = lift([*(r.view for r in views), *walls], [*maps, *wall_maps], LiftConfig(stride=1)).counts
    assert counts["free_space"] > 0.5 * base["kept"]


def test_poorly_conditioned_points_mark_occupancy_and_take_neighbour_orientations(rendered):
    from hairbot.perception.lifting import OrientedPoints

    views, _ = rendered
    maps = [OrientationMap(angle=r.angle, confidence=r.view.mask.astype(np.float32)) for r in views]
    points = lift([r.view for r in views], maps, LiftConfig(stride=1)).points
    assert points.conditioned.any()
    # Scramble the directions of the poorly conditioned half: the state's occupancy is unchanged, and voxels
    # next to conditioned ones take their orientation.
    half = points.conditioned & (np.arange(len(points.xyz)) % 2 == 0)
    dirs = points.dirs.copy()
    dirs[half] = np.random.default_rng(0).normal(size=(int(half.sum()), 3))
    mixed = OrientedPoints(**{**points.__dict__, "dirs": dirs, "conditioned": points.conditioned & ~half})
    a, b = points_to_state(points), points_to_state(mixed)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    occ = a.occupancy
    agree = np.abs(np.sum(a.orientation[occ] * b.orientation[occ], axis=-1))
    assert np.median(agree) > np.cos(np.radians(10.0))
