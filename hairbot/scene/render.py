"""RGB and depth images of a `HairScene` from any of its cameras, with every strand drawn in.

Strands are added to MuJoCo's visual scene as thin capsules (one per segment, or per run of segments when a
style has more segments than `max_hair_geoms`), so they are shaded, occluded and depth-tested with the arm,
the head and the comb. Headless: set MUJOCO_GL=egl (or osmesa) before importing mujoco.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hairbot.errors import ConfigError
from hairbot.scene.hair_scene import HairScene

HAIR_RGBA = np.array([0.45, 0.27, 0.12, 1.0], dtype=np.float32)
HAIR_WIDTH_M = 0.0008


class SceneRenderer:
    """Renders one HairScene. max_hair_geoms bounds the capsules used for the hair (all strands are drawn)."""

    def __init__(self, scene: HairScene, width: int = 640, height: int = 480, max_hair_geoms: int = 30000):
        self.scene = scene
        self.max_hair_geoms = max_hair_geoms
        self.renderer = mujoco.Renderer(scene.model, height, width, max_geom=scene.model.ngeom + max_hair_geoms + 64)

    def close(self) -> None:
        self.renderer.close()

    def render(self, camera: str, depth: bool = False) -> np.ndarray:
        """uint8 RGB [H, W, 3], or float32 depth [H, W] in metres when depth=True."""
        model = self.scene.model
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ConfigError(f"scene has no camera {camera!r}; cameras: {names}")
        r = self.renderer
        r.update_scene(self.scene.data, camera)
        self._add_hair(r.scene)
        if depth:
            r.enable_depth_rendering()
            try:
                return r.render().astype(np.float32)
            finally:
                r.disable_depth_rendering()
        return r.render()

    def _add_hair(self, scn: mujoco.MjvScene) -> None:
        x = self.scene.hair_positions("world").astype(np.float64)  # [S, N, 3]
        strands, vertices = x.shape[:2]
        room = min(self.max_hair_geoms, scn.maxgeom - scn.ngeom)
        if room <= 0:
            return
        stride = max(1, int(np.ceil(strands * (vertices - 1) / max(room, 1))))
        idx = np.unique(np.concatenate([np.arange(0, vertices, stride), [vertices - 1]]))
        for s in range(strands):
            for a, b in zip(idx[:-1], idx[1:]):
                if scn.ngeom >= scn.maxgeom:
                    return
                geom = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(
                    geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), HAIR_RGBA
                )
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, HAIR_WIDTH_M, x[s, a], x[s, b])
                scn.ngeom += 1
