"""The `physical` preset's model: signed material frames (helix handedness and pitch), materials and their
errors, the preset's place among the others, contacts switched off, a comb stroke through Cosserat hair."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.head import default_head
from hairbot.sim import PRESET_SIZES, PRESETS, HairSolver, Material, SimConfig
from hairbot.sim.material import KERATIN, WISP
from hairbot.sim.physical.frames import darboux, rest_frames
from tests.sim.helpers import comb_sweep, spiky_hair
from tests.sim.physical_helpers import free_physical, rod_material


def helix(hand: int, vertices: int = 40, radius: float = 0.005, pitch: float = 0.02, turns: float = 2.0):
    """[1, vertices, 3]: a helix hanging down from (0, 0, 0.6), right-handed for hand = 1, left for -1."""
    theta = np.linspace(0.0, 2.0 * np.pi * turns, vertices)
    x = np.stack([radius * np.cos(theta), -hand * radius * np.sin(theta), -pitch * theta / (2.0 * np.pi)], axis=1)
    return (x - x[0] + [0.0, 0.0, 0.6])[None]


def helix_pitch(x: np.ndarray) -> float:
    """Signed pitch, m, of a helical polyline [N, 3]: its advance along the root-to-tip axis per turn about
    it, positive for a right-handed helix."""
    axis = (x[-1] - x[0]) / np.linalg.norm(x[-1] - x[0])
    advance = (x - x[0]) @ axis
    flat = x - np.outer(advance, axis)
    flat -= flat.mean(axis=0)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    winding = np.unwrap(np.arctan2(flat @ v, flat @ u))
    return float(2.0 * np.pi * (advance[-1] - advance[0]) / (winding[-1] - winding[0]))


def test_rest_darboux_vectors_hold_the_handedness_of_a_helix():
    for hand in (1, -1):
        x = helix(hand)[0]
        q = rest_frames(x[None])
        seg = np.linalg.norm(np.diff(x, axis=0), axis=1)[None]
        omega = darboux(q, 0.5 * (seg[:, :-1] + seg[:, 1:]))[0]
        # The curvature direction turns in the material frame one way or the other with the torsion's sign.
        turn = omega[:-1, 0] * omega[1:, 1] - omega[:-1, 1] * omega[1:, 0]
        assert np.all(np.sign(turn) == hand), f"hand {hand}: turn signs {np.unique(np.sign(turn))}"


@pytest.mark.parametrize("hand", [1, -1])
def test_a_helix_keeps_its_handedness_and_pitch_under_gravity(hand):
    rest = helix(hand)
    material = Material(youngs_modulus=3e8, poisson_ratio=0.4, radius=3e-4, density=1300.0, bend_damping=0.02)
    solver = HairSolver(rest, free_physical(), device="cpu", material=material)
    for _ in range(100):
        solver.step()
    x = solver.positions()[0, 0]
    pitch0, pitch = helix_pitch(rest[0]), helix_pitch(x)
    assert np.sign(pitch0) == hand and np.sign(pitch) == hand, f"pitch {pitch:.4f} m, at rest {pitch0:.4f} m"
    assert abs(pitch / pitch0 - 1.0) < 0.1, f"pitch {pitch * 1e3:.2f} mm, at rest {pitch0 * 1e3:.2f} mm"
    sag = rest[0, -1, 2] - x[-1, 2]
    assert sag > 1e-4, "gravity should stretch the helix a little"


def test_materials_check_their_fields_in_one_line():
    with pytest.raises(ConfigError, match="youngs_modulus"):
        Material(youngs_modulus=-1.0, shear_modulus=1e9, radius=1e-4, density=1300.0)
    with pytest.raises(ConfigError, match="shear_modulus or poisson_ratio"):
        Material(youngs_modulus=1e9, radius=1e-4, density=1300.0)
    with pytest.raises(ConfigError, match="poisson_ratio"):
        Material(youngs_modulus=1e9, poisson_ratio=0.7, radius=1e-4, density=1300.0)
    assert Material(youngs_modulus=3e9, poisson_ratio=0.5, radius=1e-4, density=1e3).shear == pytest.approx(1e9)
    wisp = Material.wisp(50)
    assert wisp == WISP
    # n independent fibres: n times one fibre's bending stiffness and mass per length
    assert wisp.youngs_modulus * wisp.second_moment == pytest.approx(
        50 * KERATIN.youngs_modulus * KERATIN.second_moment
    )
    assert wisp.linear_density == pytest.approx(50 * KERATIN.linear_density)


def test_solver_takes_one_material_or_one_per_strand_and_rejects_others():
    hair = np.stack([helix(1)[0], helix(-1)[0]])
    cfg = free_physical()
    HairSolver(hair, cfg, device="cpu", material=rod_material())
    HairSolver(hair, cfg, device="cpu", material=[rod_material(1e8), rod_material(1e9)])
    with pytest.raises(ConfigError, match="expected 1, 2"):
        HairSolver(hair, cfg, device="cpu", material=[rod_material()] * 3)
    with pytest.raises(ConfigError, match="only with SimConfig.strand_model 'cosserat'"):
        HairSolver(hair, SimConfig.preset("cpu-small"), device="cpu", material=rod_material())
    with pytest.raises(ConfigError, match="max_speed"):
        SimConfig.preset("physical").replace(max_speed=1.0)


def test_physical_is_a_preset_like_the_others_and_leaves_them_as_they_were():
    assert {"paper", "cpu-small", "physical"} <= set(PRESETS) and set(PRESETS) == set(PRESET_SIZES)
    cfg = SimConfig.preset("physical")
    assert cfg.strand_model == "cosserat" and cfg.dt == 0.01 and cfg.damping == 1.0 and cfg.max_speed == 0.0
    for name in ("paper", "cpu-small"):
        preset = SimConfig.preset(name)
        assert preset.strand_model == "xpbd" and preset.head_contacts and preset.inter_strand_contacts


@pytest.mark.parametrize("preset", ["physical", "cpu-small"])
def test_head_contacts_switch_off(preset):
    head = default_head()
    top = head.sample_surface(400, np.random.default_rng(0))[0]
    top = top[np.argmax(top[:, 2])]
    # Strands rooted 1 cm above the crown, leaning 45 degrees down into the head: pushed out of it, or not.
    angles = np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False)
    lean = np.stack([np.cos(angles), np.sin(angles), -np.ones(6)], axis=1) / np.sqrt(2.0)
    hair = top + [0.0, 0.0, 0.01] + np.linspace(0.0, 0.05, 8)[None, :, None] * lean[:, None]
    depth = {}
    for on in (True, False):
        cfg = SimConfig.preset(preset).replace(gravity_mode="always", head_contacts=on, inter_strand_contacts=False)
        solver = HairSolver(hair, cfg, device="cpu", material=rod_material(1e6) if preset == "physical" else None)
        for _ in range(40):
            solver.step()
        depth[on] = float(head.sdf(solver.positions()[0].reshape(-1, 3)).min())
    assert depth[True] > -1e-3, f"with the head on, hair sank {-depth[True] * 1e3:.2f} mm into it"
    assert depth[False] < -0.02, "with the head off, hair should stay where the head would be"


def test_a_comb_stroke_moves_cosserat_hair_with_every_contact_on():
    hair = spiky_hair(24, 10, 0.08)
    cfg = SimConfig.preset("physical").replace(check_every=1)
    solver = HairSolver(hair, cfg, device="cpu")
    rest = solver.positions()[0]
    force = comb_sweep(solver, rest, 8)
    moved = np.linalg.norm(solver.positions()[0] - rest, axis=-1).max()
    assert force > 0.0 and moved > 2e-3
    assert solver.speed_capped_count().sum() == 0


def test_placing_cosserat_hair_turns_each_frame_onto_its_new_segment():
    """`CosseratRods.state_for_positions`: the state of hair moved elsewhere (a settled copy, a loaded file):
    every frame's d3 along its new segment, unit quaternions, frames of unmoved segments unchanged; then the
    solver runs on from it and the hair stays finite and in one piece."""
    from hairbot.sim.physical.frames import qrotate

    hair = np.stack([helix(1)[0], helix(-1)[0]])
    solver = HairSolver(hair, free_physical(), device="cpu", material=rod_material())
    rods = solver.rods
    x = rods.positions_solver()
    same = rods.state_for_positions(x)
    np.testing.assert_allclose(same["q"][:, :-1], rods.arrays.q.numpy()[:, :-1], atol=1e-6)
    moved = x.copy()
    moved[:, 1:] += 0.004 * np.sin(np.arange(1, x.shape[1]))[None, :, None] * np.array([1.0, -0.5, 0.3])
    state = rods.state_for_positions(moved)
    q = state["q"][:, :-1].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)
    e = np.diff(moved, axis=1)
    d3 = qrotate(q, np.broadcast_to([0.0, 0.0, 1.0], q[..., :3].shape))
    np.testing.assert_allclose(d3, e / np.linalg.norm(e, axis=-1, keepdims=True), atol=1e-5)
    np.testing.assert_allclose(state["x_rel"] + rods.anchor64[:, None], moved, atol=1e-6)
    rods.set(state)
    for _ in range(5):
        solver.step()
    assert np.isfinite(solver.positions()).all()
