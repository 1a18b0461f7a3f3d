"""`RobotModel`: the compiled combing scene with the arm's frames, limits and collision shapes resolved once.

The scene's files, element names and layout live in `hairbot.assets` (the names are re-exported here). MuJoCo
writes numbers with 6 significant digits, so the scene's joint ranges are rounded (by < 4e-6 rad): the IK and
the safety layer use the exact limits of `uf850_constants`, with margins, and `RobotModel` writes them back into
the compiled model.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from hairbot.assets import (  # noqa: F401  (re-exported: the names users imported from here)
    ENV_GEOMS,
    FLANGE_SITE,
    HEAD_BODY,
    HEAD_GEOM,
    IK_ROBOT_GEOMS,
    NECK_BOTTOM_Z,
    REPO_ROOT,
    SCENE_HEADER,
    T_FLANGE_TIP,
    TOOL_TIP_SITE,
    WRIST_CAMERA,
    SceneLayoutConfig,
    build_combing_spec,
    capture_mujoco_warnings,
    comb_mjcf_path,
    combing_scene_path,
    combing_scene_xml,
    uf850_mjcf_path,
    uf850_urdf_path,
    write_combing_scene,
)
from hairbot.assets import main as assets_main
from hairbot.assets import pose as _pose
from hairbot.errors import ModelError  # noqa: F401
from hairbot.robot import uf850_constants as uf850


@dataclass(frozen=True)
class CollisionShape:
    """One robot collision geom as a swept sphere in its link frame: the segment p0-p1 with radius `radius`
    (capsules and cylinders: their axis; boxes and spheres: their centre and bounding radius)."""

    name: str
    link: int  # 0 = link_base, 1..6 = link1..link6
    p0: np.ndarray  # [3] m, link frame
    p1: np.ndarray  # [3] m, link frame
    radius: float  # m


@dataclass(eq=False)
class RobotModel:
    """The compiled combing scene with the arm's frames and collision shapes resolved once.

    Build with `RobotModel.load()` (the default scene) or `RobotModel.from_model(mjmodel)`.
    """

    model: mujoco.MjModel
    path: str = ""
    qpos_adr: np.ndarray = field(init=False)  # [6] int, joint1..joint6
    flange_site: int = field(init=False)
    tip_site: int = field(init=False)

    def __post_init__(self) -> None:
        m = self.model
        try:
            self.qpos_adr = np.array([m.jnt_qposadr[m.joint(n).id] for n in uf850.JOINT_NAMES])
            self.flange_site = m.site(FLANGE_SITE).id
            self.tip_site = m.site(TOOL_TIP_SITE).id
            m.body(HEAD_BODY)
        except KeyError as exc:
            raise ModelError(f"{self.path or 'model'}: missing element {exc}; expected the combing scene") from None
        if m.nq != uf850.NUM_JOINTS:
            raise ModelError(
                f"{self.path or 'model'}: expected {uf850.NUM_JOINTS} joints in the scene, got nq = {m.nq}"
            )
        # The generated XML rounds joint ranges to 6 digits; restore the exact limits (what the IK enforces).
        jnt = [m.joint(n).id for n in uf850.JOINT_NAMES]
        if np.abs(m.jnt_range[jnt] - np.stack([uf850.JOINT_LOWER, uf850.JOINT_UPPER], 1)).max() > 1e-4:
            raise ModelError(f"{self.path or 'model'}: joint ranges differ from uf850_constants by more than rounding")
        m.jnt_range[jnt] = np.stack([uf850.JOINT_LOWER, uf850.JOINT_UPPER], 1)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "RobotModel":
        path = Path(path) if path is not None else combing_scene_path()
        if not path.exists():
            raise ModelError(f"scene file missing: {path}; run `python -m hairbot.assets --write-scene`")
        return cls(model=mujoco.MjModel.from_xml_path(str(path)), path=str(path))

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "RobotModel":
        return cls(model=model)

    # -- fixed frames --------------------------------------------------------------------------------------
    @cached_property
    def _static_data(self) -> mujoco.MjData:
        d = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, d)
        return d

    def _body_pose(self, name: str) -> np.ndarray:
        d = self._static_data
        b = self.model.body(name).id
        return _pose(d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy())

    @cached_property
    def T_world_base(self) -> np.ndarray:
        """[4, 4] the arm base (link_base) in the world."""
        return self._body_pose("link_base")

    @cached_property
    def T_world_head(self) -> np.ndarray:
        """[4, 4] the head frame in the world."""
        return self._body_pose(HEAD_BODY)

    @cached_property
    def T_head_base(self) -> np.ndarray:
        """[4, 4] the arm base in the head frame."""
        return np.linalg.inv(self.T_world_head) @ self.T_world_base

    @cached_property
    def T_base_head(self) -> np.ndarray:
        return np.linalg.inv(self.T_head_base)

    @property
    def T_flange_tip(self) -> np.ndarray:
        """[4, 4] the tool tip in the flange frame (checked against the scene's `tool_tip` site by the tests)."""
        return T_FLANGE_TIP.copy()

    @cached_property
    def home_q(self) -> np.ndarray:
        """[6] rad, the `home` keyframe."""
        try:
            key = self.model.key("home").id
        except KeyError:
            return uf850.HOME_Q.copy()
        return self.model.key_qpos[key][self.qpos_adr].copy()

    @property
    def q_lower(self) -> np.ndarray:
        return uf850.JOINT_LOWER.copy()

    @property
    def q_upper(self) -> np.ndarray:
        return uf850.JOINT_UPPER.copy()

    # -- kinematics through MuJoCo (single configurations; batched FK lives in kinematics.py) -------------
    def site_pose_world(self, q: np.ndarray, site: int | str) -> np.ndarray:
        d = mujoco.MjData(self.model)
        d.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, d)
        sid = self.model.site(site).id if isinstance(site, str) else site
        return _pose(d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy())

    def flange_pose_base(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.inv(self.T_world_base) @ self.site_pose_world(q, self.flange_site)

    # -- collision shapes -----------------------------------------------------------------------------------
    @cached_property
    def link_bodies(self) -> np.ndarray:
        """[7] body ids of link_base, link1..link6."""
        return np.array([self.model.body(n).id for n in uf850.LINK_NAMES])

    def geom_link(self, geom: int) -> int:
        """Index 0..6 of the arm link that carries a geom (through welded children such as the tool), or -1."""
        m = self.model
        body = int(m.geom_bodyid[geom])
        links = list(self.link_bodies)
        while body != 0:
            if body in links:
                return links.index(body)
            body = int(m.body_parentid[body])
        return -1

    @cached_property
    def collision_shapes(self) -> tuple[CollisionShape, ...]:
        """Every robot collision geom (arm + tool + camera) as a swept sphere in its link frame."""
        m, d = self.model, self._static_data
        shapes = []
        for g in range(m.ngeom):
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue  # visual only
            link = self.geom_link(g)
            if link < 0:
                continue  # scene geom
            T_wl = _pose(d.xpos[self.link_bodies[link]], d.xmat[self.link_bodies[link]].reshape(3, 3))
            T_wg = _pose(d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3))
            T_lg = np.linalg.inv(T_wl) @ T_wg
            gtype = m.geom_type[g]
            if gtype in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
                radius, half = m.geom_size[g][:2]  # a cylinder becomes the capsule around it (conservative)
                axis = T_lg[:3, 2] * half
                p0, p1 = T_lg[:3, 3] - axis, T_lg[:3, 3] + axis
            else:
                radius = float(m.geom_rbound[g])
                p0 = p1 = T_lg[:3, 3]
            shapes.append(
                CollisionShape(name=m.geom(g).name, link=link, p0=p0.copy(), p1=p1.copy(), radius=float(radius))
            )
        return tuple(shapes)

    def geom_ids(self, names: tuple[str, ...]) -> list[int]:
        out = []
        for n in names:
            try:
                out.append(self.model.geom(n).id)
            except KeyError:
                raise ModelError(f"{self.path or 'model'}: no geom named {n!r}") from None
        return out


@functools.cache
def default_robot() -> RobotModel:
    """The shipped combing scene (loaded once per process)."""
    return RobotModel.load()


def main(argv: list[str] | None = None) -> int:
    """`python -m hairbot.robot.model --write-scene`: the older spelling of `python -m hairbot.assets`."""
    return assets_main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
