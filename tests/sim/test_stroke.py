"""A comb stroke through a procedural hairstyle: inextensibility, no penetration, locality."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.demos.sim_stroke import demo_hair, demo_stroke
from hairbot.hair.styles import TRAIN_STYLES, make_hairstyle
from hairbot.sim import HairSolver, SimConfig, checks
from hairbot.sim.rollout import run_stroke
from hairbot.stroke import Stroke


@pytest.fixture(scope="module")
def hair() -> np.ndarray:
    return make_hairstyle(TRAIN_STYLES[0], num_strands=80, num_vertices=24, seed=0)


def test_strands_stay_inextensible_through_500_steps_of_combing(hair):
    cfg = SimConfig.preset("paper").replace(particle_radius=0.002)
    solver = HairSolver(hair.positions, cfg, twist_gap=hair.twist_gap, device="cpu")
    stroke = demo_stroke(solver.head)
    report = run_stroke(solver, stroke, 500, check_every=10)
    assert report.max_stretch < 0.01, report
    assert report.max_root_drift_m < 1e-6, report
    assert report.max_tool_force_n > 0.0, "the comb should have touched the hair"


def test_no_vertex_inside_head_or_comb_at_any_substep_of_a_fast_stroke(hair):
    # One substep per step with the paper's substep length: every substep is observed.
    paper = SimConfig.preset("cpu-small")
    cfg = paper.replace(dt=paper.substep_dt, substeps=1)
    solver = HairSolver(hair.positions, cfg, twist_gap=hair.twist_gap, device="cpu")
    base = demo_stroke(solver.head)
    fast = Stroke(tips=base.tips, axes=base.axes, duration_s=base.duration_s / 5)  # ~0.5 m/s
    steps = int(np.ceil(fast.duration_s / cfg.dt))
    report = run_stroke(solver, fast, steps, check_every=1)
    assert report.max_head_penetration_m <= 1e-3, report
    assert report.max_tool_penetration_m <= 1e-3, report
    moved = checks.strand_displacement(solver.positions()[0], hair.positions)
    assert (moved > 0.005).sum() >= 3, "the fast stroke should drag some strands"


def test_stroke_on_one_side_leaves_strands_rooted_on_the_other_side_in_place(hair):
    cfg = SimConfig.preset("cpu-small")
    assert cfg.gravity_mode == "scheduled"
    solver = HairSolver(hair.positions, cfg, twist_gap=hair.twist_gap, device="cpu")
    stroke = demo_stroke(solver.head)
    assert (stroke.tips[:, 0] > 0.03).all(), "the demo stroke runs over the +x side"
    run_stroke(solver, stroke, 250, check_every=50)
    moved = checks.strand_displacement(solver.positions()[0], hair.positions)
    other_side = hair.positions[:, 0, 0] < -0.03
    left_near = np.linalg.norm(hair.positions[:, 0, None] - stroke.tips[None], axis=-1).min(1) < 0.02
    assert other_side.sum() >= 10 and left_near.sum() >= 3
    assert moved[other_side].max() < 1e-3, f"-x side strands moved up to {moved[other_side].max():.4f} m"
    assert moved[left_near].max() > 0.005, "strands under the stroke should move"


def test_paper_preset_stroke_flings_no_strand_and_keeps_far_hair_in_place():
    # The comb's tip presses a strand's first free vertices against the scalp, where the clamped root and the
    # stiff bending and twist constraints leave them no room: without the root hair slipping under the comb
    # (and without a speed bound) the plain follow-the-leader sweep jumps whole strands, and one of these 300
    # leaves at 96 m/s and circles the head, knocking others. Its velocity correction alone already keeps them.
    hair = demo_hair("paper", None, 300, 100)
    result = {}
    for label, changes in (
        ("neither", {"roots_slip_under_comb": False, "max_speed": 0.0, "ftl_velocity_correction": 0.0}),
        ("neither, corrected sweep", {"roots_slip_under_comb": False, "max_speed": 0.0}),
        ("roots slip, no bound", {"max_speed": 0.0}),
        ("default", {}),
    ):
        cfg = SimConfig.preset("paper").replace(**changes)
        solver = HairSolver(hair.positions[None], cfg, twist_gap=hair.twist_gap, device="cpu")
        stroke = demo_stroke(solver.head)
        report = run_stroke(solver, stroke, 60, check_every=20)
        moved = checks.strand_displacement(solver.positions()[0], hair.positions)
        far = np.linalg.norm(hair.positions[:, 0, None] - stroke.tips[None], axis=-1).min(1) > 0.05
        result[label] = (report.max_speed_m_s, moved.max(), int((moved[far] > 0.005).sum()), report.max_stretch)
    assert far.sum() > 200
    assert result["neither"][0] > 10.0 and result["neither"][1] > 0.2, result  # the failure
    assert result["neither, corrected sweep"][0] < 1.0 and result["neither, corrected sweep"][1] < 0.1, result
    assert result["roots slip, no bound"][0] < 1.0, result  # the cause removed, not only bounded
    speed, flung, far_moved, stretch = result["default"]
    assert speed <= 1.0 + 1e-5, result
    assert flung < 0.1, result
    assert far_moved <= 10, result
    assert stretch < 0.01, result


@pytest.mark.parametrize("style", ["bob_fringe", "a_line_bob", "pixie"])
def test_paper_preset_keeps_styles_with_short_root_segments_at_rest(style):
    # The paper's 5 mm particles are wider than the clearance of the first vertices above the scalp; the
    # head contact distance is capped by that clearance, so nothing is pushed (or stretched) at the start.
    hair = make_hairstyle(style, num_strands=60, num_vertices=50, seed=0)
    solver = HairSolver(hair.positions, SimConfig.preset("paper"), twist_gap=hair.twist_gap, device="cpu")
    for _ in range(3):
        solver.step()
    x = solver.positions()[0]
    assert checks.max_stretch(x, hair.positions) < 1e-3
    assert checks.strand_displacement(x, hair.positions).max() < 1e-4


def test_tool_penetration_is_the_deepest_free_vertex_inside_the_comb():
    # Comb along z through the origin, radius 4 mm; a strand whose pinned root vertex sits 1 mm from the
    # comb's axis (a tip pressed onto the scalp reaches it) and whose third vertex sits 3 mm from it.
    strand = np.array([[[0.001, 0.0, 0.01], [0.02, 0.0, 0.01], [0.0, 0.003, 0.02], [0.02, 0.02, 0.02]]])
    tip, axis = np.zeros(3), np.array([0.0, 0.0, 1.0])
    assert checks.tool_penetration(strand, tip, axis, 0.16, 0.004) == pytest.approx(0.001)
    assert checks.tool_penetration(strand, tip, axis, 0.16, 0.004, pinned=0) == pytest.approx(0.003)
    assert checks.tool_penetration(strand + [0.0, 0.0, -0.05], tip, axis, 0.16, 0.004) == 0.0  # below the tip
