"""The face keep-out rule (`hairbot.robot.safety.check_face_keepout`, issue 25): the distance from a point to the
face wherever its nearest head point is, against `SafetyConfig.face_margin_m`."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.errors import ConfigError, SafetyViolation
from hairbot.head import HeadRegion, _point_triangle_distance, default_head, hairline_z, head_regions
from hairbot.robot import default_robot, plan_stroke
from hairbot.robot.safety import FaceSurface, SafetyConfig, check_face_keepout, face_keepout
from hairbot.stroke import Stroke


@pytest.fixture(scope="module")
def head():
    return default_head()


@pytest.fixture(scope="module")
def face(head):
    return FaceSurface.of(head)


def front_surface(head, x: float, z: float) -> np.ndarray:
    """The head surface point [3] m in front (+y) at height z, x: bisection of the signed distance along +y."""
    lo, hi = 0.0, 0.15
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if head.sdf(np.array([x, mid, z])) > 0 else (mid, hi)
    return np.array([x, hi, z])


def forehead_points(head) -> tuple[np.ndarray, np.ndarray]:
    """(p1, p3): p1 is 0.6 mm off the scalp 0.8 mm above the forehead's hairline (mid-sagittal plane), so about
    1 mm from the face though its nearest head point is scalp; p3 is 3 cm straight out from the same spot."""
    s = front_surface(head, 0.0, hairline_z(np.array([0.0, 0.1, 0.0])) + 0.0008)
    n = head.sdf_gradient(s)
    return s + 0.0006 * n, s + 0.03 * n


def reference_face_distance(head, p: np.ndarray, within: float = 0.01) -> float:
    """Distance from p [3] to the face as `head_regions` labels it, sampled: 200 barycentric points on every
    mesh triangle within `within` of p, the FACE or EYE ones kept (independent of `FaceSurface`; an upper
    bound, 0.2 mm above the exact distance at most on the 2 mm mesh)."""
    tri = head.vertices[head.faces].astype(np.float64)  # [F, 3, 3]
    tri = tri[np.linalg.norm(tri.mean(1) - p, axis=-1) < within]
    u, v = np.meshgrid(np.linspace(0, 1, 20), np.linspace(0, 1, 20))
    keep = u + v <= 1
    w = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], -1)  # [S, 3]
    pts = np.einsum("sk,fkd->fsd", w, tri).reshape(-1, 3)
    on_face = np.isin(head_regions(pts), (HeadRegion.FACE, HeadRegion.EYE))
    return float(np.linalg.norm(pts[on_face] - p, axis=-1).min())


def test_the_face_distance_is_exact_to_the_face_triangles(head, face):
    """Against brute force over every face triangle, at points around the face (near, far, inside the head)."""
    rng = np.random.default_rng(0)
    p = rng.uniform(face.lo - 0.03, face.hi + 0.03, (40, 3))
    a, b, c = face.triangles[:, 0], face.triangles[:, 1], face.triangles[:, 2]
    brute = np.array([_point_triangle_distance(np.broadcast_to(q, a.shape), a, b, c).min() for q in p])
    np.testing.assert_allclose(face.distance(p), brute, atol=1e-12)
    corner = face.nearest_corner(p)
    assert (corner >= brute - 1e-12).all() and (corner - face.cover_m <= brute).all()
    # The covered region: every FACE or EYE vertex, and nothing more than one edge past the hairline.
    labelled = np.isin(head.vertex_regions, (HeadRegion.FACE, HeadRegion.EYE))
    assert face.nearest_corner(head.vertices[labelled]).max() == 0.0
    assert (face.corners[:, 2] < hairline_z(face.corners) + 2 * face.cover_m * np.sqrt(3)).all()


def test_a_point_1_mm_from_the_forehead_over_the_scalp_is_rejected(head):
    p1, _ = forehead_points(head)
    sdf = float(head.sdf(p1))
    foot = p1 - sdf * head.sdf_gradient(p1)
    assert head_regions(foot) == HeadRegion.SCALP and 0.0 < sdf < 0.001  # nearest head point: the scalp
    reference = reference_face_distance(head, p1)
    assert 0.0008 < reference < 0.0015
    check = check_face_keepout(p1[None, None], np.zeros(1), SafetyConfig(), head, ["comb"])
    assert not check.passed and check.rule == "face_keepout"
    assert 0.0 <= check.value <= reference and check.limit == 0.02 and check.sample == 0
    assert "comb" in check.detail
    # A point's radius comes off its clearance (the 4 mm tool tip sphere: 3 mm into the face).
    tip = check_face_keepout(p1[None, None], np.array([0.004]), SafetyConfig(), head)
    assert tip.value == pytest.approx(check.value - 0.004)


def test_a_point_3_cm_from_the_forehead_passes(head):
    _, p3 = forehead_points(head)
    check = check_face_keepout(p3[None, None], np.zeros(1), SafetyConfig(), head)
    assert check.passed and check.value >= 0.02 and check.sample is None  # farther than the 3 cm band
    # Among others, the rule names the sample and the point that come closest.
    p1, _ = forehead_points(head)
    points = np.broadcast_to(p3, (5, 3, 3)).copy()  # [T, P, 3]
    points[3, 1] = p1
    check = check_face_keepout(points, np.zeros(3), SafetyConfig(), head, ["a", "b", "c"])
    assert not check.passed and check.sample == 3 and "b to the face" in check.detail


def test_the_face_margin_is_a_safety_config_parameter(head):
    p1, p3 = forehead_points(head)
    wide = check_face_keepout(p3[None, None], np.zeros(1), SafetyConfig(face_margin_m=0.04), head)
    assert not wide.passed and wide.limit == 0.04
    assert wide.value == pytest.approx(reference_face_distance(head, p3, within=0.05), abs=5e-4)
    assert check_face_keepout(p1[None, None], np.zeros(1), SafetyConfig(face_margin_m=0.0005), head).passed
    for bad in (-0.01, float("nan")):
        with pytest.raises(ConfigError, match="face_margin_m"):
            SafetyConfig(face_margin_m=bad).validate()


def test_a_stroke_along_the_hairline_fails_only_the_face_rule():
    """A comb over the scalp 1 cm above the forehead's hairline: every point's nearest head point is scalp, the
    comb's spheres come within a few millimetres of the forehead; `plan_stroke` rejects it for that alone."""
    head = default_head()
    s = np.array([front_surface(head, x, 0.076) for x in np.linspace(-0.035, -0.005, 6)])
    assert (head_regions(s) == HeadRegion.SCALP).all()
    normal = head.sdf_gradient(s)
    axes = normal + 0.5 * np.array([0.0, 0.0, 1.0])
    stroke = Stroke.from_tips(s + 0.0045 * normal, axes / np.linalg.norm(axes, axis=1, keepdims=True), 0.05)
    checked = plan_stroke(stroke, raise_on_violation=False)
    assert [c.rule for c in checked.report.failures] == ["face_keepout"]
    rule = checked.report.get("face_keepout")
    assert rule.value < 0.01 and rule.sample is not None
    assert face_keepout(default_robot(), checked.q, head=head) == rule
    tip = checked.tool_tip_head[rule.sample]
    assert head_regions(tip - head.sdf(tip) * head.sdf_gradient(tip)) == HeadRegion.SCALP
    with pytest.raises(SafetyViolation) as info:
        plan_stroke(stroke)
    assert info.value.rule == "face_keepout" and info.value.sample == rule.sample
