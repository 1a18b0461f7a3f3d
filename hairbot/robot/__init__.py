"""Robot side: the UFactory 850 model, kinematics, IK (mink), timing (Ruckig) and the safety checks.

The one function the executors (`hairbot.executors`) consume is `plan_stroke(stroke, q_start) ->
CheckedTrajectory`. Names are imported from their submodules on first use, so `import hairbot.robot` stays cheap.
"""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_PUBLIC = {
    "RobotModel": ".model",
    "default_robot": ".model",
    "ArmKinematics": ".kinematics",
    "IKConfig": ".ik",
    "IKResult": ".ik",
    "StrokeIK": ".ik",
    "TimingConfig": ".timing",
    "JointLimits": ".timing",
    "JointTrajectory": ".timing",
    "TimingError": ".timing",
    "time_path": ".timing",
    "SafetyConfig": ".safety",
    "SafetyReport": ".safety",
    "CheckResult": ".safety",
    "check_trajectory": ".safety",
    "check_hair_force": ".safety",
    "PlanConfig": ".plan",
    "StrokePlanner": ".plan",
    "CheckedTrajectory": ".plan",
    "plan_stroke": ".plan",
}
"""The user API (`__all__`)."""

_MORE = {
    "SceneLayoutConfig": ".model",
    "CollisionShape": ".model",
    "ModelError": ".model",
    "T_FLANGE_TIP": ".model",
    "build_combing_spec": ".model",
    "combing_scene_xml": ".model",
    "combing_scene_path": ".model",
    "write_combing_scene": ".model",
    "capture_mujoco_warnings": ".model",
    "dh_link_poses": ".kinematics",
    "dh_flange_pose": ".kinematics",
    "tool_tip_and_axis": ".kinematics",
    "flange_targets": ".ik",
    "interpolate_poses": ".ik",
    "Segment": ".timing",
    "move_at_rest": ".timing",
    "ruckig_through_states": ".timing",
    "verify_limits": ".timing",
    "arm_geometry": ".geometry",
    "head_distance": ".geometry",
}
"""Names importable from here for code written against earlier versions; not part of `__all__`."""

_MOVED = {
    "Executor": "hairbot.executors.base",
    "ExecutionResult": "hairbot.executors.base",
    "ExecutionError": "hairbot.executors.base",
    "DryRunExecutor": "hairbot.executors.base",
    "XArmConfig": "hairbot.executors.xarm",
    "XArmExecutor": "hairbot.executors.xarm",
}
"""Names that moved to `hairbot.executors`: still resolved here, with a DeprecationWarning."""

__all__ = list(_PUBLIC)
__getattr__, __dir__ = lazy_exports(__name__, {**_PUBLIC, **_MORE}, globals(), deprecated=_MOVED)
