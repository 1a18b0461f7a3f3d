"""Scene images: RGB and depth from the scene cameras with the hair drawn in."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.hair.styles import make_hairstyle
from hairbot.scene import HairScene
from hairbot.scene.render import SceneRenderer


@pytest.fixture(scope="module")
def renderer():
    scene = HairScene(make_hairstyle("long_straight_side", num_strands=60, num_vertices=16, seed=0))
    try:
        r = SceneRenderer(scene, 160, 120)
    except Exception as exc:  # no OpenGL context on this machine
        pytest.skip(f"no headless OpenGL: {exc}")
    yield r
    r.close()


def test_hair_is_drawn_and_depth_is_metric(renderer):
    with_hair = renderer.render("front")
    limit = renderer.max_hair_geoms
    renderer.max_hair_geoms = 0
    without = renderer.render("front")
    renderer.max_hair_geoms = limit
    assert with_hair.shape == (120, 160, 3) and with_hair.dtype == np.uint8
    changed = np.abs(with_hair.astype(int) - without.astype(int)).sum(-1) > 30
    assert changed.mean() > 0.005, "strands should cover part of the image"
    depth = renderer.render("front", depth=True)
    cam = renderer.scene.data.cam("front").xpos
    head = renderer.scene.T_world_head()[:3, 3]
    centre = depth[depth.shape[0] // 2, depth.shape[1] // 2]
    assert abs(centre - (np.linalg.norm(cam - head) - 0.13)) < 0.1, centre  # the face, ~13 cm before its centre


def test_unknown_camera_lists_the_cameras(renderer):
    with pytest.raises(Exception, match="cameras:.*front"):
        renderer.render("nope")
