"""Executors: run a checked joint trajectory (`hairbot.robot.plan_stroke`'s output) on something.

`DryRunExecutor` records it, `SimExecutor` runs it in the coupled MuJoCo + Warp scene, `XArmExecutor` streams it
to a real UFactory arm through xarm-python-sdk. All share `Executor.execute(checked) -> ExecutionResult`.
"""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "Executor": ".base",
    "ExecutionResult": ".base",
    "ExecutionError": ".base",
    "DryRunExecutor": ".base",
    "SimExecutor": ".sim",
    "XArmConfig": ".xarm",
    "XArmExecutor": ".xarm",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
