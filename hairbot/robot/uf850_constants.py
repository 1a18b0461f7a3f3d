"""UFactory 850 constants: every number the robot models and the controllers use, with its source.

`models/uf850/uf850.xml` (MJCF) and `models/uf850/uf850.urdf` are written from these numbers, and
`tests/robot/test_models.py` checks both compiled models against them (joint origins, axes, limits, masses,
inertias) and their forward kinematics against the DH formula here.

Sources
-------
[DH]   UFactory support article "Kinematic and Dynamic Parameters of UFACTORY 850", table 1 "Modified D-H
       Parameters" (Craig convention): https://docs.supportarticle.ufactory.cc/support_articles/developer/
       kinematic-and-dynamic-parameters/ufactory-850.html
[ROS]  xArm-Developer/xarm_ros, xarm_description: `config/kinematics/default/uf850_default_kinematics.yaml`
       (joint origins), `urdf/uf850/uf850.urdf.xacro` (joint limits, efforts, base-link inertial) and
       `config/link_inertial/xarm6_type12_HT_LDBR2.yaml` (the 850's default link inertials, which that xacro
       loads). xarm_ros2 `xarm_description/urdf/uf850/` carries the same numbers.
[SDK]  xarm-python-sdk 1.18.4 (installed): `xarm/core/config/x_config.py` XCONF.Robot.JOINT_LIMITS for
       XARM6_X12 (the 850's robot type); `xarm/x3/base.py` joint motion parameters (`_max_joint_acc`,
       `_joint_jerk`) used until the controller reports its own.
[SPEC] UFactory 850 product specification: 6 axes, 850 mm reach, 5 kg payload, max joint speed 180 deg/s.

Conventions
-----------
The DH table and the URDF joint origins describe the same chain: with the DH angle offsets (joint 2 and 3:
+90 deg) the DH frames coincide with the URDF/MJCF link frames, so a joint angle means the same physical pose in
the DH formula, the URDF, the MJCF and the SDK (`tests/robot/test_models.py` checks this to 1e-9). The ROS yaml
rounds pi/2 to 1.5708 and pi to 3.1416; we use the exact values (the rounding would tilt the flange by about
0.001 deg). At q = 0 the arm is folded: upper arm vertical, forearm pointing down, flange at
(150, 0, 238) mm in the base frame, facing down.
"""

from __future__ import annotations

import math

import numpy as np

JOINT_NAMES = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
"""Joint names in the MJCF, the URDF and every `q` array (column order)."""
LINK_NAMES = ("link_base", "link1", "link2", "link3", "link4", "link5", "link6")
"""Link (body) names, base first; link i is moved by joint i."""
NUM_JOINTS = 6

# ---------------------------------------------------------------------------------------------------------
# Kinematics.
DH_MODIFIED = np.array(
    [
        # alpha_{i-1} rad, a_{i-1} m, d_i m, theta offset_i rad        [DH] table 1, row "Joint i"
        [0.0, 0.000, 0.364, 0.0],
        [math.pi / 2, 0.000, 0.000, math.pi / 2],
        [math.pi, 0.390, 0.000, math.pi / 2],
        [-math.pi / 2, 0.150, 0.426, 0.0],
        [-math.pi / 2, 0.000, 0.000, 0.0],
        [math.pi / 2, 0.000, 0.090, 0.0],
    ]
)
"""Modified (Craig) DH rows [alpha_{i-1}, a_{i-1}, d_i, theta_offset_i]: T_{i-1,i} = Rx(alpha) Tx(a) Rz(q+off) Tz(d).
d1 = 364 mm, a2 = 390 mm, a3 = 150 mm, d4 = 426 mm, d6 = 90 mm. [DH]"""

JOINT_ORIGINS_XYZ = np.array(
    [
        [0.0, 0.0, 0.364],
        [0.0, 0.0, 0.0],
        [0.39, 0.0, 0.0],
        [0.15, 0.426, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, -0.09, 0.0],
    ]
)
"""URDF joint origin translations (parent link frame), m. [ROS] uf850_default_kinematics.yaml"""
JOINT_ORIGINS_RPY = np.array(
    [
        [0.0, 0.0, 0.0],
        [math.pi / 2, -math.pi / 2, 0.0],
        [-math.pi, 0.0, -math.pi / 2],
        [-math.pi / 2, 0.0, 0.0],
        [-math.pi / 2, 0.0, 0.0],
        [math.pi / 2, 0.0, 0.0],
    ]
)
"""URDF joint origin roll-pitch-yaw (fixed-axis x-y-z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll)), rad.
[ROS] uf850_default_kinematics.yaml, with 1.5708 -> pi/2 and 3.1416 -> pi."""
JOINT_AXIS = np.array([0.0, 0.0, 1.0])
"""Every joint turns about its own z axis. [ROS]"""

FLANGE_LINK = "link6"
"""The tool flange is the origin of link6; its +z axis points out of the flange. [ROS] (link_eef = link6)"""

# ---------------------------------------------------------------------------------------------------------
# Limits.
JOINT_LOWER = np.array(
    [-2 * math.pi, -2.303834612632515, -4.223696789826278, -2 * math.pi, -2.1642082724729685, -2 * math.pi]
)
"""Joint lower limits, rad: -360, -132, -242, -360, -124, -360 deg. [SDK] XCONF JOINT_LIMITS XARM6_X12 (= [ROS])"""
JOINT_UPPER = np.array(
    [2 * math.pi, 2.303834612632515, 0.061086523819801536, 2 * math.pi, 2.1642082724729685, 2 * math.pi]
)
"""Joint upper limits, rad: 360, 132, 3.5, 360, 124, 360 deg. [SDK] XCONF JOINT_LIMITS XARM6_X12 (= [ROS])"""
MAX_JOINT_VELOCITY = np.full(6, math.radians(180.0))
"""Max joint speed, rad/s: 180 deg/s on every joint. [SPEC]; the URDF's velocity="3.14" rounds it. [ROS]"""
MAX_JOINT_ACCELERATION = np.full(6, 20.0)
"""Max joint acceleration, rad/s^2 (1146 deg/s^2): the SDK's `_max_joint_acc`, the controller's accepted maximum
for joint moves. [SDK] base.py"""
MAX_JOINT_JERK = np.full(6, 20.0)
"""Joint jerk, rad/s^3 (1146 deg/s^3): the controller's default joint jerk for its own joint moves (SDK
`_joint_jerk`). UFactory publishes no hard jerk limit; we use the controller's own planning value. [SDK] base.py"""
JOINT_EFFORT = np.array([200.0, 200.0, 90.0, 68.0, 19.0, 19.0])
"""URDF effort limits, N m (used as MJCF actuator force ranges). [ROS] uf850.urdf.xacro"""

# ---------------------------------------------------------------------------------------------------------
# Inertials (link frames as above).
LINK_MASSES = np.array([2.2684, 4.807, 3.28, 2.237, 2.041, 1.385, 0.225])
"""Link masses, kg, link_base..link6 (total 16.24 kg). [ROS] uf850.urdf.xacro (base) and
xarm6_type12_HT_LDBR2.yaml (links 1-6). The [DH] article lists slightly different values (4.811, 3.166, 2.247,
2.12, 1.346, 0.225); we use the xarm_ros set, which the official URDF loads."""
LINK_COMS = np.array(
    [
        [-0.00025599, -2.8579e-06, 0.085749],
        [5.7e-05, 0.013842, -0.02055],
        [0.323425, 9.5e-05, 0.007586],
        [0.128834, 0.11341, 0.00978],
        [0.000266, -0.03833, -0.101915],
        [5.7e-05, -0.015267, -0.001015],
        [0.000484, -0.000334, -0.014217],
    ]
)
"""Centres of mass in the link frames, m. [ROS]"""
LINK_INERTIAS = np.array(
    [
        # ixx, iyy, izz, ixy, ixz, iyz (about the COM, link-frame axes), kg m^2   [ROS]
        [0.0063949, 0.0064375, 0.0048631, -8.0653e-07, -2.1841e-05, -4.2181e-07],
        [0.022001729, 0.018900685, 0.012270188, -1.1152e-05, 6.738e-06, -0.000364084],
        [0.007611984, 0.06420854, 0.0611757, -3.3561e-05, 0.008240021, -1.6145e-05],
        [0.009920314, 0.008923236, 0.01428481, -0.005137841, 0.002628426, 0.002412869],
        [0.019918597, 0.017515194, 0.004283807, -2.3185e-05, 5.8169e-05, 0.005878608],
        [0.002077454, 0.001109183, 0.0020357, -5.026e-06, -6.99e-07, 6.747e-06],
        [0.000130252, 0.000128308, 0.0002325, -4.285e-06, 3.19e-07, -3.86e-07],
    ]
)
"""Full inertia tensors (MuJoCo `fullinertia` order: ixx iyy izz ixy ixz iyz), kg m^2. [ROS]"""

HOME_Q = np.radians([0.0, 15.0, -55.0, 0.0, -70.0, 0.0])
"""The `home` keyframe, rad (0, 15, -55, 0, -70, 0 deg): flange facing straight down (q5 = q3 - q2) at
(0.351, 0, 0.646) m in the base frame, above and beside the head of `scenes/combing.xml`. Our choice, not
UFactory's (UFactory's zero pose is the folded q = 0)."""


def dh_transforms(q: np.ndarray) -> np.ndarray:
    """T_{i-1,i}(q_i) of the modified DH chain. q [..., 6] rad -> [..., 6, 4, 4]."""
    q = np.asarray(q, dtype=np.float64)
    alpha, a, d, offset = (DH_MODIFIED[:, k] for k in range(4))
    theta = q + offset  # [..., 6]
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(q.shape + (4, 4))
    # Rx(alpha) Tx(a) Rz(theta) Tz(d), multiplied out.
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st
    T[..., 0, 3] = a
    T[..., 1, 0] = st * ca
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -sa
    T[..., 1, 3] = -sa * d
    T[..., 2, 0] = st * sa
    T[..., 2, 1] = ct * sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = ca * d
    T[..., 3, 3] = 1.0
    return T


def dh_link_poses(q: np.ndarray) -> np.ndarray:
    """Poses of link1..link6 in the base frame by the DH formula. q [..., 6] rad -> T_base_link [..., 6, 4, 4]."""
    local = dh_transforms(q)
    out = np.empty_like(local)
    acc = local[..., 0, :, :]
    out[..., 0, :, :] = acc
    for i in range(1, NUM_JOINTS):
        acc = acc @ local[..., i, :, :]
        out[..., i, :, :] = acc
    return out


def dh_flange_pose(q: np.ndarray) -> np.ndarray:
    """T_base_flange (= link6) by the DH formula. q [..., 6] rad -> [..., 4, 4]."""
    return dh_link_poses(q)[..., -1, :, :]
