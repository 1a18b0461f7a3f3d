"""The UFactory 850 models against their constants, against each other, and the combing scene."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairbot.head import models_dir
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.kinematics import ArmKinematics, tool_tip_and_axis
from hairbot.robot.model import (
    RobotModel,
    SceneLayoutConfig,
    capture_mujoco_warnings,
    comb_mjcf_path,
    combing_scene_path,
    combing_scene_xml,
    uf850_mjcf_path,
    uf850_urdf_path,
)
from hairbot.stroke import TOOL_LENGTH_M, TOOL_RADIUS_M

RNG_SEED = 7


@pytest.fixture(scope="module")
def arm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(uf850_mjcf_path()))


@pytest.fixture(scope="module")
def pin_arm() -> ArmKinematics:
    return ArmKinematics()


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.load()


def random_configurations(n: int, seed: int = RNG_SEED) -> np.ndarray:
    return np.random.default_rng(seed).uniform(uf850.JOINT_LOWER, uf850.JOINT_UPPER, size=(n, 6))


def _full_inertia(m: mujoco.MjModel, body: int) -> np.ndarray:
    R = Rotation.from_quat(m.body_iquat[body], scalar_first=True).as_matrix()
    return R @ np.diag(m.body_inertia[body]) @ R.T


def _full_from_constants(row: np.ndarray) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = row
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# ---------------------------------------------------------------------------------------------------------
def test_mjcf_matches_constants(arm_model):
    m = arm_model
    assert tuple(m.joint(i).name for i in range(m.njnt)) == uf850.JOINT_NAMES
    np.testing.assert_allclose(m.jnt_range[:, 0], uf850.JOINT_LOWER, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.jnt_range[:, 1], uf850.JOINT_UPPER, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.jnt_axis, np.tile(uf850.JOINT_AXIS, (6, 1)), atol=1e-12)
    for i, name in enumerate(uf850.LINK_NAMES):
        b = m.body(name).id
        assert m.body_mass[b] == pytest.approx(uf850.LINK_MASSES[i], abs=1e-12)
        np.testing.assert_allclose(m.body_ipos[b], uf850.LINK_COMS[i], atol=1e-12)
        np.testing.assert_allclose(_full_inertia(m, b), _full_from_constants(uf850.LINK_INERTIAS[i]), atol=1e-9)
        if i == 0:
            continue
        np.testing.assert_allclose(m.body_pos[b], uf850.JOINT_ORIGINS_XYZ[i - 1], atol=1e-12)
        R_mj = Rotation.from_quat(m.body_quat[b], scalar_first=True).as_matrix()
        R_c = Rotation.from_euler("xyz", uf850.JOINT_ORIGINS_RPY[i - 1]).as_matrix()
        np.testing.assert_allclose(R_mj, R_c, atol=1e-12)
    assert m.body_subtreemass[m.body("link_base").id] == pytest.approx(uf850.LINK_MASSES.sum())
    key = m.key("home").id
    np.testing.assert_allclose(m.key_qpos[key], uf850.HOME_Q, atol=1e-12)
    assert m.site("attachment_site").bodyid == m.body("link6").id


def test_urdf_matches_constants(pin_arm):
    import pinocchio as pin

    model = pin_arm.model
    np.testing.assert_allclose(model.lowerPositionLimit, uf850.JOINT_LOWER, atol=1e-12)
    np.testing.assert_allclose(model.upperPositionLimit, uf850.JOINT_UPPER, atol=1e-12)
    np.testing.assert_allclose(model.velocityLimit, uf850.MAX_JOINT_VELOCITY, atol=1e-12)
    np.testing.assert_allclose(model.effortLimit, uf850.JOINT_EFFORT, atol=1e-12)
    for j in range(1, 7):
        placement = model.jointPlacements[j]
        np.testing.assert_allclose(placement.translation, uf850.JOINT_ORIGINS_XYZ[j - 1], atol=1e-12)
        R_c = Rotation.from_euler("xyz", uf850.JOINT_ORIGINS_RPY[j - 1]).as_matrix()
        np.testing.assert_allclose(placement.rotation, R_c, atol=1e-12)
        inertia = model.inertias[j]
        assert inertia.mass == pytest.approx(uf850.LINK_MASSES[j], abs=1e-12)
        np.testing.assert_allclose(inertia.lever, uf850.LINK_COMS[j], atol=1e-12)
        np.testing.assert_allclose(inertia.inertia, _full_from_constants(uf850.LINK_INERTIAS[j]), atol=1e-12)
    # The base link's inertia is merged into the universe body by Pinocchio.
    assert model.inertias[0].mass == pytest.approx(uf850.LINK_MASSES[0], abs=1e-12)
    assert isinstance(pin.__version__, str)


def test_forward_kinematics_mjcf_urdf_dh_agree(arm_model, pin_arm):
    m = arm_model
    d = mujoco.MjData(m)
    site = m.site("attachment_site").id
    qs = random_configurations(200)
    dh_links = uf850.dh_link_poses(qs)  # [200, 6, 4, 4]
    worst_pos, worst_rot = 0.0, 0.0
    for q, T_dh in zip(qs, dh_links):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T_pin = pin_arm.link_poses(q)
        for i, name in enumerate(uf850.LINK_NAMES[1:]):
            b = m.body(name).id
            T_mj = np.eye(4)
            T_mj[:3, :3] = d.xmat[b].reshape(3, 3)
            T_mj[:3, 3] = d.xpos[b]
            for A, B in ((T_mj, T_pin[i]), (T_mj, T_dh[i]), (T_pin[i], T_dh[i])):
                worst_pos = max(worst_pos, float(np.linalg.norm(A[:3, 3] - B[:3, 3])))
                worst_rot = max(
                    worst_rot, float(np.linalg.norm(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).as_rotvec()))
                )
        np.testing.assert_allclose(d.site_xpos[site], T_dh[-1][:3, 3], atol=1e-9)
    assert worst_pos < 1e-4  # 0.1 mm
    assert math.degrees(worst_rot) < 0.01
    assert worst_pos < 1e-9 and worst_rot < 1e-9  # in fact they are the same numbers


def test_zero_pose_is_the_folded_pose():
    # Hand-computed from the DH table: z = d1 + a2 - d4 - d6, x = a3, flange facing down.
    T = uf850.dh_flange_pose(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.150, 0.0, 0.364 + 0.390 - 0.426 - 0.090], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_pinocchio_jacobian_matches_finite_differences(pin_arm):
    eps = 1e-6
    for q in random_configurations(20, seed=3):
        J = pin_arm.flange_jacobian(q)
        T0 = pin_arm.flange_pose(q)
        J_fd = np.zeros((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            Tp, Tm = pin_arm.flange_pose(q + dq), pin_arm.flange_pose(q - dq)
            J_fd[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps)
            # Angular velocity in base axes: log(R_p R_m^T) / (2 eps).
            J_fd[3:, j] = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * eps)
        np.testing.assert_allclose(J, J_fd, atol=1e-7)
        # The tool tip / tool axis Jacobian, against differences of tool_tip_and_axis.
        Jt = pin_arm.tip_jacobian(q)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            tp, ap = tool_tip_and_axis(pin_arm.flange_pose(q + dq))
            tm, am = tool_tip_and_axis(pin_arm.flange_pose(q - dq))
            np.testing.assert_allclose(Jt[:3, j], (tp - tm) / (2 * eps), atol=1e-7)
            np.testing.assert_allclose(Jt[3:, j], (ap - am) / (2 * eps), atol=1e-7)
        assert np.isfinite(T0).all()


def test_pinocchio_jacobian_matches_mujoco(arm_model, pin_arm):
    m = arm_model
    d = mujoco.MjData(m)
    site = m.site("attachment_site").id
    jacp, jacr = np.zeros((3, 6)), np.zeros((3, 6))
    for q in random_configurations(20, seed=4):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, site)
        np.testing.assert_allclose(pin_arm.flange_jacobian(q), np.vstack([jacp, jacr]), atol=1e-10)


# ---------------------------------------------------------------------------------------------------------
def test_combing_scene_is_up_to_date():
    assert combing_scene_path().read_text() == combing_scene_xml(), (
        "scenes/combing.xml is stale: run `python -m hairbot.robot.model --write-scene`"
    )


@pytest.mark.parametrize(
    "path",
    [
        combing_scene_path(),
        uf850_mjcf_path(),
        models_dir() / "uf850" / "scene.xml",
        comb_mjcf_path(),
        uf850_urdf_path(),
    ],
)
def test_models_load_and_step_without_warnings(path):
    with capture_mujoco_warnings() as messages:
        m = mujoco.MjModel.from_xml_path(str(path))
        d = mujoco.MjData(m)
        if m.nkey:
            mujoco.mj_resetDataKeyframe(m, d, 0)
        for _ in range(200):
            mujoco.mj_step(m, d)
    assert messages == []
    assert d.warning.number.sum() == 0, d.warning.number
    assert np.isfinite(d.qpos).all()
    if m.nkey:  # the position servos (with gravity compensation) hold the home pose
        np.testing.assert_allclose(d.qpos, m.key_qpos[0], atol=2e-3)


def test_scene_arm_matches_bare_arm(arm_model, robot):
    scene = robot.model
    for name in uf850.LINK_NAMES[1:]:
        a, s = arm_model.body(name).id, scene.body(name).id
        np.testing.assert_allclose(scene.body_pos[s], arm_model.body_pos[a], atol=1e-6)
        np.testing.assert_allclose(np.abs(scene.body_quat[s] @ arm_model.body_quat[a]), 1.0, atol=1e-9)
        assert scene.body_mass[s] == pytest.approx(arm_model.body_mass[a], rel=1e-5)
    # MuJoCo writes 6 significant digits; RobotModel restores the exact ranges after loading.
    np.testing.assert_allclose(scene.jnt_range, arm_model.jnt_range, atol=1e-12)
    np.testing.assert_allclose(robot.home_q, uf850.HOME_Q, atol=1e-6)


def test_scene_frames_and_tool(robot):
    layout = SceneLayoutConfig()
    np.testing.assert_allclose(robot.T_world_head, layout.T_world_head(), atol=1e-9)
    np.testing.assert_allclose(robot.T_world_base, layout.T_world_base(), atol=1e-9)
    np.testing.assert_allclose(robot.T_head_base @ np.linalg.inv(robot.T_head_base), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(
        robot.T_head_base, np.linalg.inv(layout.T_world_head()) @ layout.T_world_base(), atol=1e-9
    )
    m = robot.model
    for q in random_configurations(10, seed=5):
        T_flange = robot.site_pose_world(q, "attachment_site")
        T_tip = robot.site_pose_world(q, "tool_tip")
        np.testing.assert_allclose(np.linalg.inv(T_flange) @ T_tip, robot.T_flange_tip, atol=1e-9)
        np.testing.assert_allclose(robot.flange_pose_base(q), uf850.dh_flange_pose(q), atol=1e-6)
    shaft = m.geom("comb_shaft").id
    assert m.geom_size[shaft][0] == pytest.approx(TOOL_RADIUS_M)
    assert robot.T_flange_tip[2, 3] == pytest.approx(TOOL_LENGTH_M)
    names = {s.name for s in robot.collision_shapes}
    assert {"link6_collision", "comb_shaft", "d405_housing", "link3_forearm_collision"} <= names
    # Each shape's segment, placed by its link's DH pose, matches MuJoCo's geom placement.
    d = mujoco.MjData(m)
    q = uf850.HOME_Q
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    links = np.concatenate([robot.T_world_base[None], robot.T_world_base @ uf850.dh_link_poses(q)])
    for s in robot.collision_shapes:
        g = m.geom(s.name).id
        mid = links[s.link] @ np.append(0.5 * (s.p0 + s.p1), 1.0)
        np.testing.assert_allclose(mid[:3], d.geom_xpos[g], atol=1e-6)
    for cam in ("front", "side", "overview", "wrist"):
        assert m.camera(cam).id >= 0


def test_home_keyframe_faces_down_where_documented():
    T = uf850.dh_flange_pose(uf850.HOME_Q)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)  # q5 = q3 - q2
    np.testing.assert_allclose(T[:3, 3], [0.351, 0.0, 0.646], atol=1e-3)


def test_every_public_robot_name_imports():
    import hairbot.robot as robot_pkg

    missing = [name for name in robot_pkg.__all__ if not hasattr(robot_pkg, name)]
    assert not missing, missing
    assert len(set(robot_pkg.__all__)) == len(robot_pkg.__all__)
