"""`HairScene`: the MuJoCo combing scene (xArm 850 + mannequin head + comb) coupled every step to the hair.

Each `step()` advances MuJoCo by its timestep, reads the comb's tip pose (site `tool_tip`, forward kinematics
of the arm) and the head's pose, hands both to the Warp `HairSolver`, and advances the hair by the same time,
the comb swept across the solver's substeps. The solver's substep keeps the length the simulator preset asks
for (the paper's 2 ms): a 2 ms MuJoCo step is one hair substep. The hair pushes back on the comb
(`tool_force`), for logging and the safety force limit; it does not push the arm (the arm is position
controlled and far stiffer than hair).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from hairbot.assets import HEAD_BODY, TOOL_TIP_SITE, combing_scene_path
from hairbot.errors import ConfigError
from hairbot.hair.strands import Strands
from hairbot.sim.config import SimConfig
from hairbot.sim.solver import HairSolver

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 7))


def scene_hair_config(config: SimConfig, timestep: float) -> SimConfig:
    """The hair config stepped once per MuJoCo step: dt = the MuJoCo timestep, split into substeps no longer
    than the preset's substep."""
    substeps = max(1, int(np.ceil(timestep / config.substep_dt - 1e-9)))
    return config.replace(dt=timestep, substeps=substeps)


class HairScene:
    """One world: MuJoCo arm + head + comb, and the hair on the head.

    hair: the hairstyle (rest shape) in the head frame. sim_config: hair solver preset (its dt is replaced by
    the MuJoCo timestep, see `scene_hair_config`). device: Warp device of the hair.
    """

    def __init__(
        self,
        hair: Strands,
        sim_config: SimConfig | None = None,
        *,
        device: str = "cpu",
        scene_path: str | Path | None = None,
        keyframe: str = "home",
    ):
        self.model = mujoco.MjModel.from_xml_path(str(scene_path or combing_scene_path()))
        self.data = mujoco.MjData(self.model)
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            raise ConfigError(f"scene has no keyframe {keyframe!r}")
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        mujoco.mj_forward(self.model, self.data)
        self._tip_site = self.model.site(TOOL_TIP_SITE).id
        self._head_body = self.model.body(HEAD_BODY).id
        self.arm_qpos_adr = np.array([self.model.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.hair = hair
        self.hair_config = scene_hair_config(sim_config or SimConfig.preset("cpu-small"), self.model.opt.timestep)
        self.solver = HairSolver(
            hair.positions,
            self.hair_config,
            twist_gap=hair.twist_gap,
            device=device,
            T_world_head=self.T_world_head(),
        )
        self._sync_tool(teleport=True)

    # ------------------------------------------------------------------------------------------- frames
    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def T_world_head(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self._head_body].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self._head_body]
        return T

    def tool_pose(self, frame: str = "world") -> tuple[np.ndarray, np.ndarray]:
        """Comb tip position and axis (unit, tip -> flange), in the world or head frame."""
        tip = self.data.site_xpos[self._tip_site].copy()
        axis = -self.data.site_xmat[self._tip_site].reshape(3, 3)[:, 2]  # the site's z points away from the flange
        if frame == "world":
            return tip, axis
        if frame != "head":
            raise ConfigError(f"frame must be 'world' or 'head', got {frame!r}")
        T = self.T_world_head()
        return T[:3, :3].T @ (tip - T[:3, 3]), T[:3, :3].T @ axis

    # -------------------------------------------------------------------------------------------- arm
    @property
    def arm_qpos(self) -> np.ndarray:
        return self.data.qpos[self.arm_qpos_adr].copy()

    def set_arm_qpos(self, q: np.ndarray) -> None:
        """Place the arm (no dynamics) and the comb with it, without sweeping the comb through the hair."""
        self.data.qpos[self.arm_qpos_adr] = q
        self.data.qvel[:] = 0.0
        self.data.ctrl[:6] = q
        mujoco.mj_forward(self.model, self.data)
        self._sync_tool(teleport=True)

    def step(self, arm_target: np.ndarray | None = None) -> None:
        """One MuJoCo step (position targets for the six joints, if given), then the hair over the same dt."""
        if arm_target is not None:
            self.data.ctrl[:6] = arm_target
        mujoco.mj_step(self.model, self.data)
        self._sync_tool()
        self.solver.set_head_pose(self.T_world_head())
        self.solver.step()

    def _sync_tool(self, teleport: bool = False) -> None:
        tip, axis = self.tool_pose("world")
        self.solver.set_tool(tip, axis, active=True, teleport=teleport)

    # ------------------------------------------------------------------------------------------ hair
    def hair_positions(self, frame: str = "head") -> np.ndarray:
        """[S, N, 3] m."""
        return self.solver.positions(frame)[0]

    def set_hair_positions(self, positions: np.ndarray) -> None:
        """Place the hair at positions [S, N, 3] m, head frame, at rest (zero velocities), e.g. the hairstyle
        settled under gravity; the solver's rest shape (rest lengths, angles, roots) stays the hairstyle's."""
        from hairbot.sim.frames import matrix
        from hairbot.sim.solver import SolverState

        x = np.asarray(positions, dtype=np.float32)
        now = self.solver.get_state()
        if x.shape != now.positions.shape[1:] or not np.isfinite(x).all():
            raise ConfigError(f"hair positions: expected finite {now.positions.shape[1:]}, got {x.shape}")
        T = matrix(now.head_pose.astype(np.float64))[0]  # T_solver_head
        self.solver.set_state(
            SolverState(
                positions=(x.astype(np.float64) @ T[:3, :3].T + T[:3, 3])[None].astype(np.float32),
                velocities=np.zeros_like(now.positions),
                gravity_on=now.gravity_on,
                resting=np.zeros_like(now.resting),
                head_pose=now.head_pose,
                tool=now.tool,
                steps=now.steps,
            )
        )

    def hair_strands(self) -> Strands:
        return Strands(positions=self.hair_positions("head"), style=self.hair.style, twist_gap=self.hair.twist_gap)

    def tool_force(self) -> np.ndarray:
        """[3] N, mean force of the hair on the comb over the last step, world frame."""
        return self.solver.tool_force()[0]
