"""Deprecated location: `SimExecutor` lives in `hairbot.executors.sim` (this module re-exports it)."""

import warnings

from hairbot.executors.sim import SimExecutor

warnings.warn("hairbot.robot.sim_executor moved to hairbot.executors.sim", DeprecationWarning, stacklevel=2)

__all__ = ["SimExecutor"]
