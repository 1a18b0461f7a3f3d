"""Deprecated location: the executors live in `hairbot.executors` (this module re-exports them)."""

import warnings

from hairbot.executors.base import DryRunExecutor, ExecutionError, ExecutionResult, Executor
from hairbot.executors.xarm import XArmConfig, XArmExecutor

warnings.warn("hairbot.robot.executors moved to hairbot.executors", DeprecationWarning, stacklevel=2)

__all__ = ["DryRunExecutor", "ExecutionError", "ExecutionResult", "Executor", "XArmConfig", "XArmExecutor"]
