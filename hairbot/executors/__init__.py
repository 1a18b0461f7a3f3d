"""Executors: run a checked joint trajectory (`hairbot.robot.plan_stroke`'s output) on something.

`DryRunExecutor` records it, `SimExecutor` runs it in the coupled MuJoCo + Warp scene, `XArmExecutor` streams it
to a real UFactory arm through xarm-python-sdk, watched by a `Watchdog` (`watchdog`) after the controller's own
limits are set and verified (`controller_limits`), and writes a run log (`runlog`, read back by
`hairbot replay`). All share `Executor.execute(checked) -> ExecutionResult`.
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
    "WatchdogConfig": ".watchdog",
    "ControllerLimitsConfig": ".controller_limits",
    "RunLog": ".runlog",
    "read_run_log": ".runlog",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
