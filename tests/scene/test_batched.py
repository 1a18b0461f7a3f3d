"""B worlds in MuJoCo Warp + one batched hair solver match the single-world scene, world by world."""

from __future__ import annotations

import numpy as np

from hairbot.hair.styles import make_hairstyle
from hairbot.robot import plan_stroke
from hairbot.scene import HairScene
from hairbot.scene.batched import BatchedHairScene
from hairbot.stroke import Track, scalp_stroke


def targets_at(checked, t: float) -> np.ndarray:
    return Track(checked.t, checked.q).at(t)


def test_batched_worlds_match_the_single_scene():
    hair = make_hairstyle("short_crop", num_strands=40, num_vertices=12, seed=0)
    single = HairScene(hair)
    head = single.solver.head
    strokes = [
        scalp_stroke(head, [0.55, 0.35, 1.0], [0.55, -0.35, 1.0], poses=4),
        scalp_stroke(head, [-0.2, 0.4, 1.0], [0.3, -0.3, 1.0], poses=4),
    ]
    plans = [plan_stroke(s, single.arm_qpos) for s in strokes]
    batched = BatchedHairScene(hair, 2, device="cpu")
    for k in range(150):
        t = (k + 1) * single.dt
        batched.step(np.stack([targets_at(p, t) for p in plans]))
        single.step(targets_at(plans[1], t))
    np.testing.assert_allclose(batched.arm_qpos()[1], single.arm_qpos, atol=1e-5)
    np.testing.assert_allclose(batched.tool_pose()[0][1], single.tool_pose()[0], atol=1e-5)
    np.testing.assert_allclose(batched.hair_positions()[1], single.hair_positions(), atol=1e-4)
    assert np.abs(batched.arm_qpos()[0] - batched.arm_qpos()[1]).max() > 1e-3, "worlds follow their own targets"
