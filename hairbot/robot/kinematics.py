"""Forward kinematics and Jacobians of the UFactory 850: Pinocchio (from the URDF) and the batched DH formula.

Three implementations agree (tests/robot/test_models.py, < 1e-9 m): MuJoCo on the MJCF (what the IK steps
with), Pinocchio on the URDF (`ArmKinematics`, the reference for Jacobians: tests compare it to finite
differences and to MuJoCo's `mj_jacSite`), and `dh_link_poses` (numpy, batched over samples; the safety layer
runs it on whole trajectories at once).

Frames: everything here is in the arm's base frame; q is [..., 6] rad in joint1..joint6 order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hairbot.assets import T_FLANGE_TIP, uf850_urdf_path
from hairbot.errors import ModelError
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.uf850_constants import dh_flange_pose, dh_link_poses

__all__ = ["ArmKinematics", "dh_flange_pose", "dh_link_poses", "tool_tip_and_axis"]


def tool_tip_and_axis(
    T_base_flange: np.ndarray, T_flange_tip: np.ndarray = T_FLANGE_TIP
) -> tuple[np.ndarray, np.ndarray]:
    """Tool tip position and tool axis (unit, tip -> flange, the `Stroke` convention) from flange poses.
    T_base_flange [..., 4, 4] -> (tip [..., 3], axis [..., 3]) in the same frame as the input."""
    T_tip = T_base_flange @ T_flange_tip
    return T_tip[..., :3, 3], -T_tip[..., :3, 2]


class ArmKinematics:
    """Pinocchio model of `models/uf850/uf850.urdf`: flange pose and Jacobians in the base frame."""

    def __init__(self, urdf_path: str | Path | None = None):
        import pinocchio as pin

        path = Path(urdf_path) if urdf_path is not None else uf850_urdf_path()
        if not path.exists():
            raise ModelError(f"URDF missing: {path}")
        self._pin = pin
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != uf850.JOINT_NAMES:
            raise ModelError(f"{path}: expected joints {uf850.JOINT_NAMES}, got {tuple(names)}")
        self.flange_frame = self.model.getFrameId(uf850.FLANGE_LINK)
        self.link_frames = [self.model.getFrameId(n) for n in uf850.LINK_NAMES[1:]]

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (uf850.NUM_JOINTS,):
            raise ValueError(f"expected q of shape (6,), got {q.shape}")
        return q

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """T_base_link for link1..link6. q [6] -> [6, 4, 4]."""
        q = self._check(q)
        self._pin.framesForwardKinematics(self.model, self.data, q)
        return np.stack([self.data.oMf[f].homogeneous for f in self.link_frames])

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        """T_base_flange. q [6] -> [4, 4]."""
        q = self._check(q)
        self._pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.flange_frame].homogeneous.copy()

    def flange_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the flange, [6, 6]: rows (v_x, v_y, v_z, w_x, w_y, w_z) of the flange origin's
        linear velocity and the angular velocity, both in base-frame axes (Pinocchio LOCAL_WORLD_ALIGNED)."""
        q = self._check(q)
        pin = self._pin
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.flange_frame, pin.LOCAL_WORLD_ALIGNED).copy()

    def tip_jacobian(self, q: np.ndarray, T_flange_tip: np.ndarray = T_FLANGE_TIP) -> np.ndarray:
        """Jacobian of the tool tip position and of the tool axis direction, [6, 6]: rows d(tip)/dq (3) then
        d(axis)/dq (3), base frame. axis = -z of the tip frame (tip -> flange)."""
        J = self.flange_jacobian(q)
        T = self.flange_pose(q)
        r = T[:3, :3] @ T_flange_tip[:3, 3]  # flange origin -> tip, base axes
        axis = -(T[:3, :3] @ T_flange_tip[:3, 2])
        Jv, Jw = J[:3], J[3:]
        J_tip = Jv + np.cross(Jw.T, r).T  # v_tip = v + w x r
        J_axis = np.cross(Jw.T, axis).T  # d(axis) = w x axis
        return np.vstack([J_tip, J_axis])
