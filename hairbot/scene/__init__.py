"""The MuJoCo combing scene coupled to the Warp hair solver (one world, or a batch with MuJoCo Warp), and its
rendering."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "HairScene": ".hair_scene",
    "scene_hair_config": ".hair_scene",
    "BatchedHairScene": ".batched",
    "SceneRenderer": ".render",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
