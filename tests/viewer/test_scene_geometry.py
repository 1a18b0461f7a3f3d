"""The scene layer: the combing scene's visual meshes, their poses and the arm's motion."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hairbot.assets import HEAD_BODY, combing_scene_path
from hairbot.errors import ModelError
from hairbot.robot.uf850_constants import HOME_Q
from hairbot.viewer.primitives import primitive_mesh
from hairbot.viewer.scene_geometry import VISUAL_GROUPS, SceneGeometry


@pytest.fixture(scope="module")
def scene() -> SceneGeometry:
    return SceneGeometry()


def test_visual_geoms_only_with_valid_meshes(scene):
    m = scene.model
    assert len(scene.meshes) == len(scene.geom_ids) > 10
    assert all(int(m.geom_group[g]) in VISUAL_GROUPS for g in scene.geom_ids)
    names = {mesh.name for mesh in scene.meshes}
    assert {"table", "head_collision", "link1_visual", "comb_shaft_visual"} <= names
    for mesh in scene.meshes:
        assert mesh.vertices.ndim == 2 and mesh.vertices.shape[1] == 3 and len(mesh.faces)
        assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
    assert scene.floor_z == pytest.approx(-0.75)


def test_arm_moves_and_the_rest_stays(scene):
    scene.set_arm(HOME_Q)
    p0, _ = scene.poses()
    tip0 = scene.tool_tip_world()
    scene.set_arm(HOME_Q + np.radians([30, 0, 0, 0, 0, 0]))
    p1, _ = scene.poses()
    moves = np.array([mesh.moves for mesh in scene.meshes])
    moved = np.linalg.norm(p1 - p0, axis=-1) > 1e-6
    assert moved[moves].any() and not moved[~moves].any()
    assert np.linalg.norm(scene.tool_tip_world() - tip0) > 0.05
    path = scene.tip_path_world(np.stack([HOME_Q, HOME_Q]))
    np.testing.assert_allclose(path[0], tip0, atol=1e-9)
    with pytest.raises(ModelError, match="6 finite angles"):
        scene.set_arm(np.zeros(3))
    scene.set_arm(HOME_Q)


def test_head_frame_matches_mujoco(scene):
    model = mujoco.MjModel.from_xml_path(str(combing_scene_path()))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = model.body(HEAD_BODY).id
    np.testing.assert_allclose(scene.T_world_head()[:3, 3], data.xpos[body])
    np.testing.assert_allclose(scene.T_world_head()[:3, :3], data.xmat[body].reshape(3, 3), atol=1e-12)


@pytest.mark.parametrize(
    ("kind", "size", "volume"),
    [
        ("sphere", (0.1, 0, 0), 4 / 3 * np.pi * 0.1**3),
        ("capsule", (0.1, 0.2, 0), np.pi * 0.01 * 0.4 + 4 / 3 * np.pi * 0.1**3),
        ("cylinder", (0.1, 0.2, 0), np.pi * 0.01 * 0.4),
        ("box", (0.1, 0.2, 0.3), 8 * 0.006),
        ("ellipsoid", (0.1, 0.2, 0.3), 4 / 3 * np.pi * 0.006),
    ],
)
def test_primitives_are_closed_outward_meshes_of_the_right_size(kind, size, volume):
    v, f = primitive_mesh(kind, np.array(size))
    a, b, c = (v[f[:, i]].astype(np.float64) for i in range(3))
    signed = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0  # > 0: faces wound outward
    assert signed == pytest.approx(volume, rel=0.06)


def test_unknown_primitive():
    with pytest.raises(ModelError, match="geom type"):
        primitive_mesh("hfield", np.zeros(3))
