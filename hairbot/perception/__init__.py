"""Hair state estimation from multi-view RGB-D (paper: "Model-based Robot Hair Styling System", appendix
"More Details on Closed-loop Hair Styling"): 2D orientation maps (`orientation`), pinhole cameras and views
(`cameras`), rendered views of simulated hair (`render`), lifting to oriented 3D points and the volumetric
state (`lifting`), capture poses around the head (`capture`) and the whole pipeline (`pipeline`). Names load
their modules on first use."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "PerceptionError": ".exceptions",
    "ViewError": ".exceptions",
    "OrientationConfig": ".orientation",
    "OrientationEstimator": ".orientation",
    "OrientationMap": ".orientation",
    "estimate_orientation": ".orientation",
    "estimate_orientation_torch": ".orientation",
    "orientation_to_rgb": ".orientation",
    "Intrinsics": ".cameras",
    "View": ".cameras",
    "look_at": ".cameras",
    "project": ".cameras",
    "RenderConfig": ".render",
    "RenderedView": ".render",
    "render_view": ".render",
    "LiftConfig": ".lifting",
    "LiftResult": ".lifting",
    "OrientedPoints": ".lifting",
    "lift": ".lifting",
    "points_to_state": ".lifting",
    "CaptureConfig": ".capture",
    "CapturePlan": ".capture",
    "capture_directions": ".capture",
    "plan_capture": ".capture",
    "sphere_poses": ".capture",
    "load_views": ".capture_files",
    "save_views": ".capture_files",
    "PerceptionConfig": ".pipeline",
    "PerceptionResult": ".pipeline",
    "estimate_state": ".pipeline",
    "view_quality": ".pipeline",
    "SimulatedCapture": ".simulate",
    "capture_poses": ".simulate",
    "render_views": ".simulate",
    "simulated_hair": ".simulate",
    "state_errors": ".simulate",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
