"""The scene layer: the MuJoCo combing scene (`scenes/combing.xml`: xArm 850, head, comb, table, stand) as
triangle meshes with world poses, for a given arm configuration.

Visual geoms only (groups 0-2; the collision capsules of group 3 and the sites are left out). Mesh geoms keep
MuJoCo's (re-centred) mesh vertices; primitives are tessellated (`hairbot.viewer.primitives`); planes become
the viewer's floor grid (`floor_z`). Poses come from MuJoCo's forward kinematics: world frame, z up, m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hairbot.assets import HEAD_BODY, TOOL_TIP_SITE, combing_scene_path
from hairbot.errors import ModelError
from hairbot.robot.uf850_constants import JOINT_NAMES
from hairbot.viewer.primitives import primitive_mesh

VISUAL_GROUPS = (0, 1, 2)
"""MuJoCo geom groups drawn (the scene's visual and environment geoms)."""
_PRIMITIVES = {
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
}


@dataclass(frozen=True)
class GeomMesh:
    """One visual geom: vertices [V, 3] float32 m and faces [F, 3] int32 in the geom frame, RGB uint8, opacity,
    and whether it moves with the arm."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    opacity: float
    moves: bool


class SceneGeometry:
    """The combing scene's visual meshes and their poses. model_path: a MuJoCo scene (default the combing
    scene); keyframe: the arm configuration before any is set (the scene's "home")."""

    def __init__(self, model_path: str | Path | None = None, keyframe: str = "home"):
        path = Path(model_path or combing_scene_path())
        try:
            self.model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise ModelError(f"{path}: MuJoCo cannot load it ({str(exc).splitlines()[0]})") from None
        self.path = path
        self.data = mujoco.MjData(self.model)
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key >= 0:
            mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        mujoco.mj_forward(self.model, self.data)
        m = self.model
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self.arm_qpos_adr = np.array([m.jnt_qposadr[j] for j in joints]) if min(joints) >= 0 else None
        """qpos addresses of joint1..joint6, or None for a scene without the arm."""
        self.head_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HEAD_BODY)
        self.tip_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_TIP_SITE)
        self.geom_ids, self.meshes, self.floor_z = self._meshes()

    def _meshes(self) -> tuple[list[int], list[GeomMesh], float | None]:
        m = self.model
        ids, meshes, floor_z = [], [], None
        for g in range(m.ngeom):
            if int(m.geom_group[g]) not in VISUAL_GROUPS:
                continue
            kind = int(m.geom_type[g])
            if kind == mujoco.mjtGeom.mjGEOM_PLANE:
                floor_z = float(self.data.geom_xpos[g][2])
                continue
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                k = int(m.geom_dataid[g])
                v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
                f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
                vertices = m.mesh_vert[v0 : v0 + nv].astype(np.float32)
                faces = m.mesh_face[f0 : f0 + nf].astype(np.int32)
            elif kind in _PRIMITIVES:
                vertices, faces = primitive_mesh(_PRIMITIVES[kind], m.geom_size[g])
            else:
                continue
            mat = int(m.geom_matid[g])
            rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
            color = tuple(int(round(255 * float(c))) for c in rgba[:3])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            meshes.append(GeomMesh(name, vertices, faces, color, float(rgba[3]), self._moves(int(m.geom_bodyid[g]))))
            ids.append(g)
        return ids, meshes, floor_z

    def _moves(self, body: int) -> bool:
        """Whether `body` hangs below a joint (the arm and what it carries)."""
        m = self.model
        while body > 0:
            if m.body_jntnum[body] > 0:
                return True
            body = int(m.body_parentid[body])
        return False

    def set_arm(self, q: np.ndarray | None) -> None:
        """Put the arm at joint angles q [6] rad (None: leave it) and run forward kinematics."""
        if q is None:
            return
        if self.arm_qpos_adr is None:
            raise ModelError(f"{self.path}: has no arm joints {list(JOINT_NAMES)} to set")
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (len(JOINT_NAMES),) or not np.isfinite(q).all():
            raise ModelError(f"arm configuration: expected {len(JOINT_NAMES)} finite angles (rad), received {q}")
        self.data.qpos[self.arm_qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World poses of `meshes` at the current configuration: (positions [G, 3] m, wxyz [G, 4])."""
        ids = np.asarray(self.geom_ids, dtype=np.int64)
        wxyz = np.zeros((len(ids), 4))
        for i, g in enumerate(ids):
            mujoco.mju_mat2Quat(wxyz[i], self.data.geom_xmat[g])
        return self.data.geom_xpos[ids].copy(), wxyz

    def T_world_head(self) -> np.ndarray:
        """[4, 4] the head frame in the world (identity for a scene without a head body)."""
        T = np.eye(4)
        if self.head_body >= 0:
            T[:3, :3] = self.data.xmat[self.head_body].reshape(3, 3)
            T[:3, 3] = self.data.xpos[self.head_body]
        return T

    def tool_tip_world(self) -> np.ndarray | None:
        """[3] m, the comb tip (site `tool_tip`) in the world, or None without one."""
        return None if self.tip_site < 0 else self.data.site_xpos[self.tip_site].copy()

    def tip_path_world(self, qs: np.ndarray) -> np.ndarray:
        """Tip positions [T, 3] m (world) for arm configurations qs [T, 6] rad; leaves the arm at qs[-1]."""
        out = []
        for q in np.asarray(qs, dtype=np.float64).reshape(-1, len(JOINT_NAMES)):
            self.set_arm(q)
            tip = self.tool_tip_world()
            if tip is not None:
                out.append(tip)
        return np.asarray(out).reshape(-1, 3)
