"""Checks the xArm executor makes before the arm moves, each written to the run log as a `check` line.

    check_head         the head re-measured by a monitor (`hairbot.robot.head_pose.HeadMonitor`): if it moved
                       beyond the monitor's limits, re-plan through a hook, or refuse
    check_planned_tip  the plan's tool tip against the head at its measured pose: refuse a plan that would go
                       deeper than the watchdog allows (the watchdog would stop it mid-stroke)
    check_start        the measured joints against the trajectory's first sample

A refusal raises `Refusal` (one-line `reason`); nothing has moved. `write(kind, **fields)` is the run log's
writer (or a no-op).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from hairbot.executors.watchdog import tip_clearances
from hairbot.robot.plan import CheckedTrajectory


class Refusal(Exception):
    """The run is refused (or aborted) for `reason`."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


Write = Callable[..., None]


def check_head(
    monitor: Any,
    replan: Callable[[CheckedTrajectory, Any], CheckedTrajectory | None] | None,
    checked: CheckedTrajectory,
    validate: Callable[[CheckedTrajectory], None],
    write: Write,
) -> tuple[CheckedTrajectory, np.ndarray, str]:
    """Re-measure the head -> (the trajectory to run, T_base_head [4, 4] measured, "" or why it was re-planned).
    A re-planned trajectory passes `validate` (the executor's common checks) first."""
    motion = monitor.check()
    T_base_head = np.asarray(motion.T_base_head, dtype=np.float64)
    write(
        "check",
        rule="head_motion",
        passed=not motion.moved,
        value=motion.shift_m,
        limit=motion.limit_m,
        unit="m",
        detail=motion.reason,
        angle_deg=motion.angle_deg,
        T_base_head=T_base_head,
    )
    if not motion.moved:
        return checked, T_base_head, ""
    replanned = replan(checked, motion) if replan is not None else None
    if replanned is None:
        raise Refusal(f"{motion.reason}; re-plan from the new head pose (nothing moved)")
    validate(replanned)
    return replanned, T_base_head, motion.reason


def check_planned_tip(checked: CheckedTrajectory, T_base_head: np.ndarray, max_penetration_m: float, write: Write):
    """Refuse if the planned tool tip goes more than max_penetration_m into the head at T_base_head."""
    from hairbot.head import default_head
    from hairbot.robot.model import default_robot

    clearance = tip_clearances(checked.q, default_head(), T_base_head, default_robot().T_flange_tip)
    k = int(np.argmin(clearance))
    passed = bool(clearance[k] >= -max_penetration_m)
    write(
        "check",
        rule="tip_clearance_planned",
        passed=passed,
        value=clearance[k],
        limit=-max_penetration_m,
        unit="m",
        detail=f"the planned tool tip against the head at its measured pose, worst at sample {k}",
    )
    if not passed:
        raise Refusal(
            f"at the head's measured pose the planned tool tip goes {-clearance[k] * 1000:.1f} mm into the head at "
            f"sample {k} (the watchdog allows {max_penetration_m * 1000:g} mm); re-plan from the new head pose "
            "(nothing moved)"
        )


def check_start(checked: CheckedTrajectory, q_meas: np.ndarray, tolerance_rad: float, write: Write) -> None:
    """Refuse unless the measured joints q_meas [6] rad match the trajectory's first sample within tolerance."""
    offset = float(np.abs(q_meas - checked.trajectory.q[0]).max())
    write(
        "check",
        rule="start_offset",
        passed=offset <= tolerance_rad,
        value=offset,
        limit=tolerance_rad,
        unit="rad",
        detail="measured joints vs the trajectory's first sample",
    )
    if offset > tolerance_rad:
        raise Refusal(
            f"the arm is {math.degrees(offset):.2f} deg from the trajectory start (tolerance "
            f"{math.degrees(tolerance_rad):.2f} deg); plan from the measured configuration"
        )
