"""A browser viewer (viser) of the combing scene and what hairbot writes: `hairbot sim` runs, datasets,
closed-loop episodes, arm plans and execution logs, played back on a timeline with toggles for the hair, the
voxel state, the motion map, the keep-out zones and the tool path (`hairbot view`). Each layer's data is built
as plain arrays (`payloads`) before the server sends it. Names load their modules on first use."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "Viewer": ".app",
    "ViewerConfig": ".app",
    "serve": ".app",
    "ViewerError": ".errors",
    "PortInUse": ".errors",
    "Frame": ".source",
    "Source": ".source",
    "open_source": ".source",
    "save_episode_strands": ".episode_source",
    "LayerToggles": ".layers",
    "LayerBuilder": ".layers",
    "Segments": ".payloads",
    "Points": ".payloads",
    "SceneGeometry": ".scene_geometry",
    "strand_segments": ".hair",
    "voxel_points": ".voxels",
    "motion_points": ".motion",
    "is_hair_color": ".colors",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
