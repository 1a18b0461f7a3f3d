"""`BatchedHairScene`: B combing worlds stepped together: the arms in MuJoCo Warp, the hair in one batched
`HairSolver`, both on one Warp device, coupled on the device every step (no host round trip).

For dataset generation and planning rollouts. World b's arm follows its own joint targets; its comb pose
(site `tool_tip`) is copied straight from MuJoCo Warp's site arrays into the hair solver.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

from hairbot.assets import HEAD_BODY, TOOL_TIP_SITE, combing_scene_path
from hairbot.errors import ConfigError
from hairbot.hair.strands import Strands
from hairbot.scene.hair_scene import ARM_JOINTS, scene_hair_config
from hairbot.sim.config import SimConfig
from hairbot.sim.solver import HairSolver


@wp.kernel
def comb_pose_from_sites(
    site_xpos: wp.array2d(dtype=wp.vec3),
    site_xmat: wp.array2d(dtype=wp.mat33),
    site: int,
    tip: wp.array(dtype=wp.vec3),
    axis: wp.array(dtype=wp.vec3),
):
    """Comb tip and axis (tip -> flange: minus the tip site's z) of every world."""
    w = wp.tid()
    m = site_xmat[w, site]
    tip[w] = site_xpos[w, site]
    axis[w] = -wp.vec3(m[0, 2], m[1, 2], m[2, 2])


class BatchedHairScene:
    """hairs: one hairstyle for every world, or one per world (same strand and vertex counts)."""

    def __init__(
        self,
        hairs: Strands | Sequence[Strands],
        worlds: int,
        sim_config: SimConfig | None = None,
        *,
        device: str = "cuda:0",
        keyframe: str = "home",
    ):
        hairs = [hairs] * worlds if isinstance(hairs, Strands) else list(hairs)
        if len(hairs) != worlds:
            raise ConfigError(f"expected 1 or {worlds} hairstyles, got {len(hairs)}")
        self.worlds = worlds
        self.device = wp.get_device(device)
        self.mj_model = mujoco.MjModel.from_xml_path(str(combing_scene_path()))
        mj_data = mujoco.MjData(self.mj_model)
        key = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            raise ConfigError(f"scene has no keyframe {keyframe!r}")
        mujoco.mj_resetDataKeyframe(self.mj_model, mj_data, key)
        mujoco.mj_forward(self.mj_model, mj_data)
        # The worlds replay trajectories the robot stack checked (`hairbot.robot.safety` keeps the arm off the
        # head, stand and table), so MuJoCo's contact pipeline only costs: its collision kernels are slow to
        # compile and there are no contacts to find.
        self.mj_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.arm_qpos_adr = np.array([self.mj_model.joint(j).qposadr[0] for j in ARM_JOINTS])
        if self.mj_model.nu != len(ARM_JOINTS):  # step() writes the arm targets as the whole control vector
            raise ConfigError(
                f"the combing scene must have the arm's {len(ARM_JOINTS)} position actuators only, "
                f"found {self.mj_model.nu}"
            )
        self._tip_site = self.mj_model.site(TOOL_TIP_SITE).id
        head = self.mj_model.body(HEAD_BODY).id
        T_world_head = np.eye(4)
        T_world_head[:3, :3] = mj_data.xmat[head].reshape(3, 3)
        T_world_head[:3, 3] = mj_data.xpos[head]
        self.T_world_head = T_world_head
        with wp.ScopedDevice(self.device):
            self.model = mjw.put_model(self.mj_model)
            self.data = mjw.put_data(self.mj_model, mj_data, nworld=worlds)
        self.dt = float(self.mj_model.opt.timestep)
        self.hair_config = scene_hair_config(sim_config or SimConfig.preset("cpu-small"), self.dt)
        self.solver = HairSolver(
            np.stack([h.positions for h in hairs]),
            self.hair_config,
            twist_gap=[h.twist_gap for h in hairs],
            device=str(self.device),
            T_world_head=np.broadcast_to(T_world_head, (worlds, 4, 4)),
        )
        self._tip = wp.zeros(worlds, dtype=wp.vec3, device=self.device)
        self._axis = wp.zeros(worlds, dtype=wp.vec3, device=self.device)
        tip, axis = self.tool_pose()
        self.solver.set_tool(tip, axis, active=True, teleport=True)

    def _read_comb(self) -> None:
        wp.launch(
            comb_pose_from_sites,
            dim=self.worlds,
            device=self.device,
            inputs=[self.data.site_xpos, self.data.site_xmat, self._tip_site, self._tip, self._axis],
        )

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Comb tips and axes of all worlds, world frame: ([B, 3], [B, 3])."""
        self._read_comb()
        return self._tip.numpy().astype(np.float64), self._axis.numpy().astype(np.float64)

    def set_arm_qpos(self, q: np.ndarray) -> None:
        """Place every world's arm ([B, 6] or [6] rad, no dynamics) and its comb, without a sweep."""
        qpos = self.data.qpos.numpy()
        qpos[:, self.arm_qpos_adr] = np.broadcast_to(q, (self.worlds, 6))
        self.data.qpos.assign(qpos)
        self.data.qvel.zero_()
        self._set_arm_targets(q)
        with wp.ScopedDevice(self.device):
            mjw.kinematics(self.model, self.data)
        tip, axis = self.tool_pose()
        self.solver.set_tool(tip, axis, active=True, teleport=True)

    def _set_arm_targets(self, q: np.ndarray) -> None:
        """Position targets [B, 6] or [6] rad as the whole control vector: host -> device only, no read-back
        (a device sync) per step."""
        self.data.ctrl.assign(np.broadcast_to(q, (self.worlds, 6)).astype(np.float32))

    def step(self, arm_targets: np.ndarray | None = None) -> None:
        """One MuJoCo Warp step of every world (position targets [B, 6], if given), then the hair."""
        if arm_targets is not None:
            self._set_arm_targets(arm_targets)
        with wp.ScopedDevice(self.device):
            mjw.step(self.model, self.data)
        self._read_comb()
        self.solver.set_tool_from_device(self._tip, self._axis)
        self.solver.step()

    def arm_qpos(self) -> np.ndarray:
        return self.data.qpos.numpy()[:, self.arm_qpos_adr].astype(np.float64)

    def hair_positions(self, frame: str = "head") -> np.ndarray:
        """[B, S, N, 3] m."""
        return self.solver.positions(frame)
