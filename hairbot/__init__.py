"""hairbot: model-based robot hair care.

Built: a Warp XPBD strand simulator (`HairSolver`), procedural and file hairstyles (`Strands`), the MuJoCo
combing scene with a UFactory 850 coupled to the hair (`HairScene`, `BatchedHairScene`), the volumetric hair
state and its metrics (`HairState`, `cd_point`, `err_ori`, `cd_strand`), stroke planning with IK, timing and
safety checks (`plan_stroke`), executors for a dry run, the simulation and the real arm, and the synthetic
combing dataset (`hairbot.data`); the learned dynamics models and their training (`hairbot.dynamics`, not
yet trained) and the MPPI planner (`Planner`). To come: trained weights and perception.

Every name below is imported on first use, so `import hairbot` is cheap and loads no Warp kernels.
"""

from __future__ import annotations

from hairbot._lazy import lazy_exports

__version__ = "0.1.0"

_WHERE = {
    # errors
    "HairbotError": "hairbot.errors",
    "ConfigError": "hairbot.errors",
    "HairFileError": "hairbot.errors",
    "ModelError": "hairbot.errors",
    "SafetyViolation": "hairbot.errors",
    "SimulationDiverged": "hairbot.errors",
    "UnreachablePose": "hairbot.errors",
    # head, strokes, hair
    "HeadModel": "hairbot.head",
    "default_head": "hairbot.head",
    "Stroke": "hairbot.stroke",
    "Strands": "hairbot.hair.strands",
    "make_hairstyle": "hairbot.hair.styles",
    "load_hair": "hairbot.hair.io",
    "save_hair": "hairbot.hair.io",
    # simulator
    "HairSolver": "hairbot.sim.solver",
    "SimConfig": "hairbot.sim.config",
    # state and metrics
    "GridConfig": "hairbot.state.grid",
    "HairState": "hairbot.state.grid",
    "voxelize_strands": "hairbot.state.voxelize",
    "cd_point": "hairbot.metrics",
    "err_ori": "hairbot.metrics",
    "cd_strand": "hairbot.metrics",
    # scene
    "HairScene": "hairbot.scene.hair_scene",
    "BatchedHairScene": "hairbot.scene.batched",
    # robot planning
    "RobotModel": "hairbot.robot.model",
    "PlanConfig": "hairbot.robot.plan",
    "CheckedTrajectory": "hairbot.robot.plan",
    "plan_stroke": "hairbot.robot.plan",
    "SafetyConfig": "hairbot.robot.safety",
    # executors
    "DryRunExecutor": "hairbot.executors.base",
    "SimExecutor": "hairbot.executors.sim",
    "XArmConfig": "hairbot.executors.xarm",
    "XArmExecutor": "hairbot.executors.xarm",
    # planning
    "Planner": "hairbot.planning.planner",
    "PlannerConfig": "hairbot.planning.planner",
    "PlanResult": "hairbot.planning.planner",
    "MPPIConfig": "hairbot.planning.mppi",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
