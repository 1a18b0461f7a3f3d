"""The model files and the combing scene they assemble: file locations, element names, the scene layout.

Models (menagerie layout): `models/uf850/uf850.xml` + `uf850.urdf` (the bare arm; flange site
`attachment_site`), `models/tool/comb.xml` (the comb + wrist D405, body frame = flange frame), the head mesh
`models/head/head.stl` (head frame, metres).

The combing scene `scenes/combing.xml` is generated from those three files and `SceneLayoutConfig` by
`build_combing_spec` (MuJoCo's mjSpec attach: the tool onto the flange site, the arm onto its mount). MJCF
cannot attach a sub-model at a site of another attached sub-model, and copying the arm into the scene would give
the arm two sources; so the layout lives here, the models in their folders, and the XML is the build artefact
(`python -m hairbot.assets --write-scene`; `tests/robot/test_models.py` fails when it is stale).

Frames (names carry them): world (z up, table top at z = 0), base (the arm's link_base), head (origin at the
head centre, y = face, z = up, x = the subject's right: right-handed; hairbot/head.py), flange (link6), tip (the
tool tip on the tool centre line, z along the tool away from the flange). `T_a_b` maps b coordinates to a:
p_a = T_a_b @ p_b.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hairbot.errors import ConfigError, ModelError
from hairbot.head import models_dir
from hairbot.stroke import TOOL_LENGTH_M

REPO_ROOT = Path(__file__).resolve().parents[1]


def uf850_mjcf_path() -> Path:
    return models_dir() / "uf850" / "uf850.xml"


def uf850_urdf_path() -> Path:
    return models_dir() / "uf850" / "uf850.urdf"


def comb_mjcf_path() -> Path:
    return models_dir() / "tool" / "comb.xml"


def combing_scene_path() -> Path:
    return REPO_ROOT / "scenes" / "combing.xml"


FLANGE_SITE = "attachment_site"
TOOL_TIP_SITE = "tool_tip"
HEAD_BODY = "head"
HEAD_GEOM = "head_collision"
WRIST_CAMERA = "wrist"
T_FLANGE_TIP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, TOOL_LENGTH_M], [0.0, 0.0, 0.0, 1.0]]
)
T_FLANGE_TIP.setflags(write=False)
"""Tool tip in the flange frame: the comb is coaxial with the flange, tip 0.16 m out (models/tool/comb.xml)."""
ENV_GEOMS = ("table", "head_collision", "head_stand")
"""Static scene geoms the arm must not touch (IK collision avoidance pairs them with the arm's geoms)."""
IK_ROBOT_GEOMS = (
    "link3_elbow_collision",
    "link3_collision",
    "link3_forearm_collision",
    "link4_collision",
    "link5_collision",
    "link5_neck_collision",
    "link6_collision",
    "comb_adapter",
    "d405_housing",
)
"""Robot collision geoms checked against `ENV_GEOMS` by the IK. The comb shaft is not among them: its tip touches
the scalp by design; the safety layer checks the shaft against the head's signed distance instead."""


# ---------------------------------------------------------------------------------------------------------
# Scene layout and generation.
@dataclass(kw_only=True)
class SceneLayoutConfig:
    """Where things stand in `scenes/combing.xml`. World frame: z up, table top at z = 0."""

    base_pos_world: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Arm base (link_base origin) in the world, m; the base is not rotated (T_world_base = translation)."""
    head_pos_world: tuple[float, float, float] = (0.45, 0.0, 0.30)
    """Head-frame origin (head centre) in the world, m: 45 cm in front of the arm, 30 cm above the table (the
    neck on a 12 cm stand). Chosen so that every scalp point is reachable with the tool along the outward normal."""
    head_yaw_rad: float = 0.0
    """Head rotation about world z. 0: the face looks along world +y, the subject's right is world +x (away from
    the arm), so the arm stands at the subject's left and front-to-back strokes run across the arm's front."""
    table_half_size: tuple[float, float] = (0.55, 0.5)
    """Table top half extents in x and y, m (centred 25 cm in front of the base)."""
    stand_radius_m: float = 0.02
    """Radius of the pole that holds the head (from the table to the neck)."""
    camera_distance_m: float = 0.85
    """Distance of the front and side cameras from the head centre."""

    def validate(self) -> None:
        for name in ("base_pos_world", "head_pos_world"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.isfinite(value).all():
                raise ConfigError(f"SceneLayoutConfig.{name}: expected 3 finite numbers, got {getattr(self, name)!r}")
        if self.head_pos_world[2] + NECK_BOTTOM_Z <= 0.0:
            raise ConfigError(
                f"SceneLayoutConfig.head_pos_world: the neck bottom must be above the table (z > {-NECK_BOTTOM_Z:.3f}),"
                f" got z = {self.head_pos_world[2]}"
            )
        if not (0.0 < self.stand_radius_m < 0.05):
            raise ConfigError(f"SceneLayoutConfig.stand_radius_m: expected in (0, 0.05) m, got {self.stand_radius_m}")
        if self.camera_distance_m <= 0.3:
            raise ConfigError(f"SceneLayoutConfig.camera_distance_m: expected > 0.3 m, got {self.camera_distance_m}")

    def T_world_head(self) -> np.ndarray:
        return pose(np.asarray(self.head_pos_world, float), _rot_z(self.head_yaw_rad))

    def T_world_base(self) -> np.ndarray:
        return pose(np.asarray(self.base_pos_world, float), np.eye(3))


NECK_BOTTOM_Z = -0.183
"""Bottom of the head mesh's neck in the head frame (hairbot.head.NECK_Z[0]); the stand meets it there."""


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose(p: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def _look_at_xyaxes(pos: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> str:
    """MuJoCo camera `xyaxes` for a camera at pos looking at target (MuJoCo cameras look along -z, +y up)."""
    forward = target - pos
    forward = forward / np.linalg.norm(forward)
    x = np.cross(forward, np.asarray(up))
    x = x / np.linalg.norm(x)
    y = np.cross(-forward, x)
    return _fmt(np.concatenate([x, y]))


def _environment_xml(layout: SceneLayoutConfig) -> str:
    """The scene without the robot: table, head on its stand, lights, cameras, and the arm mount frame."""
    from hairbot.head import EYE_CENTERS, EYE_RADIUS

    T_wh = layout.T_world_head()
    head = T_wh[:3, 3]
    R_wh = T_wh[:3, :3]
    yaw = layout.head_yaw_rad
    quat = f"{math.cos(yaw / 2):.9g} 0 0 {math.sin(yaw / 2):.9g}"
    neck_xy_head = np.array([0.0, -0.015, 0.0])  # hairbot.head.NECK_CENTER_XY
    stand_top = head + R_wh @ (neck_xy_head + np.array([0.0, 0.0, NECK_BOTTOM_Z + 0.01]))
    stand_bottom = np.array([stand_top[0], stand_top[1], 0.0])
    tx, ty = layout.table_half_size
    d = layout.camera_distance_m
    aim = head + np.array([0.0, 0.0, 0.02])
    front = head + R_wh @ np.array([0.0, d, 0.12])  # in front of the face
    side = head + R_wh @ np.array([d, 0.0, 0.15])  # at the subject's right, facing the arm across the head
    overview = head + R_wh @ np.array([0.55 * d, 0.75 * d, 0.55 * d])
    base = np.asarray(layout.base_pos_world, float)
    eyes = "\n".join(
        f'      <site name="eye_{side_name}" type="sphere" size="{EYE_RADIUS:.6g}" pos="{_fmt(c)}" group="5" '
        f'rgba="1 0 0 0.35"/>'
        for side_name, c in zip(("right", "left"), EYE_CENTERS)  # EYE_CENTERS: +x (the subject's right) first
    )
    return f"""<mujoco model="combing">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="{_fmt((head + base) / 2 + np.array([0, 0, 0.15]))}" extent="1.1"/>
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
    <material name="table" rgba="0.55 0.45 0.35 1" specular="0.1"/>
    <material name="stand" rgba="0.25 0.25 0.27 1" specular="0.3"/>
    <material name="skin" rgba="0.87 0.72 0.62 1" specular="0.15" shininess="0.3"/>
    <mesh name="head" file="../models/head/head.stl"/>
  </asset>
  <default>
    <default class="scene">
      <geom contype="2" conaffinity="1" group="1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="{_fmt(head + np.array([0.4, 0.6, 1.2]))}" dir="{_fmt(-np.array([0.4, 0.6, 1.2]))}"
      directional="true" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="{_fmt(head + np.array([-0.8, -0.6, 0.9]))}" dir="{_fmt(-np.array([-0.8, -0.6, 0.9]))}"
      directional="true" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.75" material="groundplane" contype="0"
      conaffinity="0"/>
    <geom name="table" class="scene" type="box" size="{tx:.6g} {ty:.6g} 0.02"
      pos="{base[0] + 0.25:.6g} {base[1]:.6g} -0.02" material="table"/>
    <geom name="head_stand" class="scene" type="cylinder" size="{layout.stand_radius_m:.6g}"
      fromto="{_fmt(stand_bottom)} {_fmt(stand_top)}" material="stand"/>
    <geom name="head_stand_foot" class="scene" type="cylinder" size="0.08 0.006"
      pos="{_fmt(stand_bottom + [0, 0, 0.006])}" material="stand"/>
    <body name="{HEAD_BODY}" pos="{_fmt(head)}" quat="{quat}">
      <!-- The head frame: origin at the head centre, x = subject's right, y = face, z = up. Static collider:
           MuJoCo collides with the mesh's convex hull; hairbot.head's signed distance field is exact. -->
      <geom name="{HEAD_GEOM}" class="scene" type="mesh" mesh="head" material="skin" group="0"/>
      <site name="head_frame" size="0.01" group="5"/>
{eyes}
    </body>
    <frame name="arm_mount" pos="{_fmt(base)}"/>
    <camera name="front" pos="{_fmt(front)}" xyaxes="{_look_at_xyaxes(front, aim)}" fovy="40"/>
    <camera name="side" pos="{_fmt(side)}" xyaxes="{_look_at_xyaxes(side, aim + np.array([-0.1, 0, 0.1]))}"
      fovy="55"/>
    <camera name="overview" pos="{_fmt(overview)}"
      xyaxes="{_look_at_xyaxes(overview, (head + base) / 2 + np.array([0, 0, 0.2]))}" fovy="60"/>
  </worldbody>
</mujoco>
"""


SCENE_HEADER = (
    "<!-- GENERATED by `python -m hairbot.assets --write-scene` from models/uf850/uf850.xml,\n"
    "     models/tool/comb.xml, models/head/head.stl and hairbot.assets.SceneLayoutConfig. Do not edit by hand:\n"
    "     change those and regenerate (tests/robot/test_models.py fails while this file is stale).\n"
    "     The UFactory 850 on a table, the comb + D405 on its flange, the mannequin head on a stand in front of it.\n"
    "     Cameras: front (facing the face), side (subject's right), overview, wrist (the D405). -->\n"
)


def build_combing_spec(layout: SceneLayoutConfig | None = None) -> mujoco.MjSpec:
    """The combing scene as an mjSpec: environment + arm (on `arm_mount`) + comb (on the flange site)."""
    layout = layout or SceneLayoutConfig()
    layout.validate()
    for path in (uf850_mjcf_path(), comb_mjcf_path(), models_dir() / "head" / "head.stl"):
        if not path.exists():
            raise ModelError(f"model file missing: {path}")
    env = mujoco.MjSpec.from_string(_environment_xml(layout))
    env.modelfiledir = str(combing_scene_path().parent)
    arm = mujoco.MjSpec.from_file(str(uf850_mjcf_path()))
    tool = mujoco.MjSpec.from_file(str(comb_mjcf_path()))
    with _quiet_empty_prefix():
        # Empty prefixes keep the names of the model files (joint1..joint6, attachment_site, tool_tip, ...);
        # they are unique across the three files, which compiling the spec verifies.
        arm.site(FLANGE_SITE).attach_body(tool.body("comb"), "", "")
        env.frame("arm_mount").attach_body(arm.body("link_base"), "", "")
    return env


@contextlib.contextmanager
def capture_mujoco_warnings() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings (the C-level `mju_warning` messages) instead of printing them."""
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)


_EMPTY_PREFIX = "empty prefix"


@contextlib.contextmanager
def _quiet_empty_prefix() -> Iterator[None]:
    """Silence only MuJoCo's 'attaching with an empty prefix' notice (C and Python); re-emit anything else."""
    with capture_mujoco_warnings() as messages, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=f".*{_EMPTY_PREFIX}.*", category=UserWarning)
        yield
    for message in messages:
        if _EMPTY_PREFIX not in message:
            warnings.warn(f"MuJoCo: {message}", stacklevel=3)


def combing_scene_xml(layout: SceneLayoutConfig | None = None) -> str:
    """The text of `scenes/combing.xml` for a layout."""
    spec = build_combing_spec(layout)
    with _quiet_empty_prefix():
        spec.compile()  # raises on name clashes or bad references
        xml = spec.to_xml()
    return SCENE_HEADER + xml


def write_combing_scene(path: str | Path | None = None, layout: SceneLayoutConfig | None = None) -> Path:
    path = Path(path) if path is not None else combing_scene_path()
    if path.resolve().parent != combing_scene_path().parent.resolve():
        raise ModelError(f"the scene refers to ../models relative to scenes/; write it there, not to {path}")
    path.write_text(combing_scene_xml(layout))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hairbot.assets", description="Model and scene utilities.")
    parser.add_argument("--write-scene", action="store_true", help="regenerate scenes/combing.xml")
    args = parser.parse_args(argv)
    if args.write_scene:
        print(f"wrote {write_combing_scene()}")
    else:
        parser.print_help()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
