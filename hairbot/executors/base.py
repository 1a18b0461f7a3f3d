"""Executors: run a checked joint trajectory on something. One small interface, `Executor.execute`.

    result = executor.execute(checked)      # checked: plan.CheckedTrajectory -> ExecutionResult

`Executor.execute` refuses a trajectory whose safety report failed (raising the report's SafetyViolation), one
with no checks, or one whose arrays are writable (plan_stroke returns them read-only, so what was checked is
what runs), then calls the subclass's `_run`. Implementations:

- `DryRunExecutor`: records every trajectory and its checks; moves nothing.
- `XArmExecutor` (`hairbot.executors.xarm`): streams the joint targets to a UFactory arm with xarm-python-sdk
  (`XArmAPI`) in servo mode.
- `SimExecutor` (`hairbot.executors.sim`): the arm in MuJoCo, the hair in Warp, coupled per step.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hairbot.errors import HairbotError, SafetyViolation
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.plan import CheckedTrajectory


class ExecutionError(HairbotError):
    """An executor could not run a trajectory (refused before moving, or aborted while moving)."""


@dataclass
class ExecutionResult:
    """What happened when a trajectory was executed."""

    executor: str
    completed: bool
    samples_sent: int
    duration_s: float
    aborted_reason: str = ""
    recovered_to_safe_pose: bool | None = None
    log: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    """Executor-specific outputs (e.g. a simulator's per-sample hair force); not serialised by to_json."""

    def to_json(self) -> dict:
        return {
            "executor": self.executor,
            "completed": self.completed,
            "samples_sent": self.samples_sent,
            "duration_s": self.duration_s,
            "aborted_reason": self.aborted_reason,
            "recovered_to_safe_pose": self.recovered_to_safe_pose,
            "log": list(self.log),
        }


class Executor(abc.ABC):
    """Runs checked trajectories. Subclasses implement `_run`; `execute` does the checks common to all."""

    name = "executor"

    def execute(self, checked: CheckedTrajectory) -> ExecutionResult:
        """Run a planned, checked trajectory. Raises SafetyViolation if its report failed, ExecutionError if it
        was modified after planning or cannot be run."""
        self.validate(checked)
        return self._run(checked)

    def validate(self, checked: CheckedTrajectory) -> None:
        """The checks common to every executor (see `execute`); raises, or returns None."""
        if not isinstance(checked, CheckedTrajectory):
            raise ExecutionError(
                f"{self.name}: expected a plan.CheckedTrajectory (from plan_stroke), got {type(checked).__name__}"
            )
        checked.report.raise_if_failed()
        if not checked.report.checks:
            raise ExecutionError(f"{self.name}: the trajectory has no safety checks; plan it with plan_stroke")
        q = checked.trajectory.q
        if q.flags.writeable or checked.trajectory.t.flags.writeable:
            raise ExecutionError(f"{self.name}: trajectory arrays must be read-only (as plan_stroke returns them)")
        outside = (q < uf850.JOINT_LOWER) | (q > uf850.JOINT_UPPER) | ~np.isfinite(q)
        if outside.any():
            raise SafetyViolation("joint_position", int(np.argmax(outside.any(axis=1))), math.nan, 0.0)

    @abc.abstractmethod
    def _run(self, checked: CheckedTrajectory) -> ExecutionResult:
        """Execute a trajectory that passed every check."""


class DryRunExecutor(Executor):
    """Records trajectories and their checks; moves nothing."""

    name = "dry-run"

    def __init__(self) -> None:
        self.history: list[CheckedTrajectory] = []

    def _run(self, checked: CheckedTrajectory) -> ExecutionResult:
        self.history.append(checked)
        tr = checked.trajectory
        return ExecutionResult(
            executor=self.name,
            completed=True,
            samples_sent=0,
            duration_s=tr.duration_s,
            log=[
                f"dry run: {len(tr)} samples at {tr.rate_hz:g} Hz, {tr.duration_s:.2f} s, "
                f"{len(checked.report.checks)} checks passed"
            ],
        )
