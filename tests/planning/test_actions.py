"""The stroke action space: decode stays on the scalp within the bounds, the prefilter, the cached robot check."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hairbot.errors import ConfigError
from hairbot.head import CRANIUM_CENTER, HeadRegion, default_head, head_regions
from hairbot.planning.actions import PARAMETERS, ActionConfig, ActionSpace
from hairbot.robot import PlanConfig, SafetyConfig, default_robot, plan_stroke
from hairbot.robot.safety import face_keepout


def uniform(space: ActionSpace, count: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return space.lower + (space.upper - space.lower) * torch.rand(count, space.dim, generator=g, dtype=torch.float64)


def test_decoded_strokes_ride_the_scalp_at_their_depth_tilt_length_and_speed():
    space = ActionSpace()
    head = default_head()
    p = uniform(space, 64)
    ok = space.prefilter(p)
    assert 0.3 < ok.mean() < 1.0  # the box reaches past the hairline; the prefilter cuts those
    p = p[torch.as_tensor(ok)]
    for params, stroke in zip(p.numpy(), space.decode(p)):
        v = dict(zip(PARAMETERS, params))
        comb = stroke.tips[1:-1]
        height = head.sdf(comb)
        assert np.abs(height - v["depth_m"]).max() < 2e-3
        normals = head.sdf_gradient(comb)
        assert (head_regions(comb - normals * height[:, None]) == HeadRegion.SCALP).all()
        tilt = np.degrees(np.arccos(np.clip((stroke.axes[1:-1] * normals).sum(-1), -1, 1)))
        assert np.abs(tilt - v["tilt_deg"]).max() < 5.0
        surface = comb - normals * height[:, None]
        radius = np.linalg.norm(surface[0] - CRANIUM_CENTER)
        arc = np.arccos(np.clip(np.dot(*(_unit(surface[[0, -1]] - CRANIUM_CENTER))), -1, 1)) * radius
        assert arc == pytest.approx(v["length_m"], rel=0.05)
        path = np.linalg.norm(np.diff(stroke.tips, axis=0), axis=1).sum()
        assert stroke.duration_s == pytest.approx(path / v["speed_m_s"])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_heading_turns_the_comb_direction_about_the_normal():
    space = ActionSpace()
    crown = np.array([[90.0, 0.0, 0.0, 0.05, 0.006, 0.08, 30.0], [90.0, 0.0, 180.0, 0.05, 0.006, 0.08, 30.0]])
    forward, back = space.decode(crown)
    assert forward.tips[-2, 1] - forward.tips[1, 1] > 0.04  # heading 0 combs toward the face (+y)
    assert back.tips[-2, 1] - back.tips[1, 1] < -0.04  # 180 toward the nape
    side = space.decode(np.array([[90.0, 0.0, 90.0, 0.05, 0.006, 0.08, 30.0]]))[0]
    assert abs(side.tips[-2, 0] - side.tips[1, 0]) > 0.04


def test_the_prefilter_rejects_paths_over_the_face_and_ears():
    space = ActionSpace()
    over_face = [60.0, 60.0, 0.0, 0.12, 0.006, 0.08, 30.0]  # from the forehead down over the face
    over_ear = [35.0, -30.0, -90.0, 0.12, 0.006, 0.08, 30.0]  # down the side, over the +x ear
    crown = [90.0, -20.0, 180.0, 0.06, 0.006, 0.08, 30.0]
    assert space.prefilter(np.array([over_face, over_ear, crown])).tolist() == [False, False, True]


def test_the_robot_check_is_cached_and_says_none_for_infeasible_actions():
    space = ActionSpace()
    crown = torch.tensor([90.0, -20.0, 180.0, 0.06, 0.006, 0.08, 30.0], dtype=torch.float64)
    checked = space.check(crown)
    assert checked is not None and checked.passed
    assert space.check(crown) is checked and space.stats.cache_hits == 1
    # The same stroke planned directly passes too (the check is the robot layer's own).
    assert plan_stroke(space.decode(crown[None])[0]).passed
    unreachable = torch.tensor([49.508, -35.974, -124.431, 0.058, 0.009, 0.07, 25.487], dtype=torch.float64)
    assert space.prefilter(unreachable[None])[0] and space.check(unreachable) is None
    assert space.stats.checked == 2 and space.stats.feasible == 1 and sum(space.stats.rejections.values()) == 1


def test_a_stroke_at_the_forehead_is_rejected_by_the_robot_face_rule_as_face_margin():
    """Over the scalp toward the forehead's hairline (the prefilter passes it): the comb comes within 2 cm of the
    face, so the robot layer's face rule rejects it, counted as "face_margin"."""
    space = ActionSpace()
    near = np.array([90.0, 62.0, 180.0, 0.05, 0.006, 0.08, 30.0])
    assert space.prefilter(near[None])[0]
    assert space.check(near) is None and dict(space.stats.rejections) == {"face_margin": 1}
    rule = face_keepout(default_robot(), plan_stroke(space.decode(near[None])[0], raise_on_violation=False).q)
    assert not rule.passed and rule.value < 0.02


def test_the_face_margin_reaches_the_robot_layer():
    assert ActionSpace().plan_config is None  # the robot layer's defaults already ask 2 cm
    wide = ActionSpace(ActionConfig(face_margin_m=0.05))
    assert wide.plan_config.safety.face_margin_m == 0.05
    # It tightens a given PlanConfig (a copy), never loosens it.
    given = PlanConfig(safety=SafetyConfig(face_margin_m=0.03))
    assert ActionSpace(ActionConfig(face_margin_m=0.0), plan_config=given).plan_config is given
    tight = ActionSpace(ActionConfig(face_margin_m=0.04), plan_config=given).plan_config
    assert tight.safety.face_margin_m == 0.04 and given.safety.face_margin_m == 0.03
    assert tight.safety.eye_margin_m == given.safety.eye_margin_m and tight.ik == given.ik
    # A crown stroke far from the face passes with 5 cm too.
    crown = np.array([90.0, -20.0, 180.0, 0.06, 0.006, 0.08, 30.0])
    assert wide.check(crown) is not None


def test_bad_bounds_and_parameters_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"^ActionConfig\.length_m: expected \(low, high\)"):
        ActionSpace(ActionConfig(length_m=(0.1, 0.05)))
    with pytest.raises(ConfigError, match=r"expected finite parameters \[B, 7\]"):
        ActionSpace().decode(np.zeros((2, 5)))
    with pytest.raises(ConfigError, match="valid: polar_deg"):
        ActionSpace().index("angle")
