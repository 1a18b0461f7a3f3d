"""Drive a `HairSolver` along a comb stroke, step by step, tracking the physical checks."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hairbot.sim import checks
from hairbot.sim.solver import HairSolver
from hairbot.stroke import Stroke


@dataclass
class RolloutReport:
    """Worst values over a rollout (world 0 unless the solver has one world; all worlds are checked)."""

    steps: int = 0
    wall_s: float = 0.0
    max_stretch: float = 0.0
    max_head_penetration_m: float = 0.0
    max_tool_penetration_m: float = 0.0
    max_root_drift_m: float = 0.0
    max_speed_m_s: float = 0.0  # fastest particle (solver frame: relative to a head that stays put)
    speed_capped_particles: int = 0  # particles SimConfig.max_speed slowed at least once (most of any world)
    max_tool_force_n: float = 0.0
    tool_force_n: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["steps_per_s"] = self.steps / self.wall_s if self.wall_s > 0 else float("nan")
        return d


def tool_pose_at(stroke: Stroke | None, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """Tool tip, axis and whether it is in the scene at time t (inactive before/after the stroke)."""
    if stroke is None or t > stroke.duration_s:
        return np.array([0.0, 0.0, 10.0]), np.array([0.0, 0.0, 1.0]), False
    tip, axis = stroke.at(t)
    return tip, axis, True


def run_stroke(
    solver: HairSolver,
    stroke: Stroke | None,
    steps: int,
    *,
    check_every: int = 1,
    on_step: Callable[[int, HairSolver], None] | None = None,
) -> RolloutReport:
    """Step the solver `steps` times with the comb following `stroke` (the same stroke in every world, head
    frame == world frame when the heads sit at the origin), then without it once the stroke has ended.
    Checks run every `check_every` steps (they copy positions off the device)."""
    report = RolloutReport()
    rest = solver.rest_positions()
    cfg = solver.config
    solver.reset_speed_capped()
    pinned = cfg.pinned_vertices
    tip, axis, active = tool_pose_at(stroke, 0.0)
    solver.set_tool(tip, axis, active=active, teleport=True)
    start = time.perf_counter()
    for step in range(steps):
        tip, axis, active = tool_pose_at(stroke, (step + 1) * cfg.dt)
        solver.set_tool(tip, axis, active=active)
        solver.step()
        force = float(np.linalg.norm(solver.tool_force(), axis=1).max())
        report.tool_force_n.append(force)
        report.max_tool_force_n = max(report.max_tool_force_n, force)
        if (step + 1) % check_every == 0 or step == steps - 1:
            x = solver.positions("head")
            report.max_stretch = max(report.max_stretch, checks.max_stretch(x, rest))
            report.max_head_penetration_m = max(
                report.max_head_penetration_m, checks.head_penetration(solver.head, x, pinned)
            )
            report.max_root_drift_m = max(report.max_root_drift_m, checks.root_drift(x, rest, pinned))
            report.max_speed_m_s = max(report.max_speed_m_s, float(solver.particle_speeds().max()))
            if active:
                report.max_tool_penetration_m = max(
                    report.max_tool_penetration_m,
                    checks.tool_penetration(
                        x, tip, axis, cfg.tool_length, cfg.tool_radius, pinned, solver.comb_passes_over
                    ),
                )
        if on_step is not None:
            on_step(step, solver)
    report.steps = steps
    report.speed_capped_particles = int(solver.speed_capped_count().max())
    report.wall_s = time.perf_counter() - start
    return report
