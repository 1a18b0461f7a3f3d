"""`SimExecutor`: runs a checked joint trajectory in the coupled MuJoCo + Warp `HairScene`.

The trajectory's samples (Ruckig's control rate, rad) are interpolated linearly (`hairbot.stroke.Track`) to
MuJoCo steps and sent as position targets to the arm's actuators; the hair follows the simulated comb. The
hair's reaction force on the comb is checked against the safety layer's force limit at every step: a violation
stops the arm where it is (its targets freeze) and the run ends as aborted, as the real executor would.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hairbot.executors.base import ExecutionError, ExecutionResult, Executor
from hairbot.robot.plan import CheckedTrajectory
from hairbot.robot.safety import SafetyConfig, check_hair_force
from hairbot.scene.hair_scene import HairScene
from hairbot.stroke import Track

START_TOLERANCE_RAD = 1e-3
"""The scene's arm must already stand at the trajectory's first sample (no silent jumps)."""


class SimExecutor(Executor):
    """Executes trajectories in a `HairScene`; `result.data` holds the per-step hair force and final hair."""

    name = "sim"

    def __init__(
        self,
        scene: HairScene,
        safety: SafetyConfig | None = None,
        settle_s: float = 0.0,
        on_step: Callable[[int], None] | None = None,
    ):
        self.scene = scene
        self.safety = safety or SafetyConfig()
        self.settle_s = settle_s
        """Time to keep simulating (arm holding its last target) after the trajectory ends."""
        self.on_step = on_step
        """Called with the step index after every MuJoCo step (e.g. to record video frames)."""

    def _run(self, checked: CheckedTrajectory) -> ExecutionResult:
        scene = self.scene
        t, q = checked.t, checked.q
        joints = Track(t, q)
        gap = np.abs(scene.arm_qpos - q[0]).max()
        if gap > START_TOLERANCE_RAD:
            raise ExecutionError(
                f"sim: the scene's arm is {gap:.4f} rad from the trajectory's start; place it there first "
                f"(HairScene.set_arm_qpos) or plan from the scene's configuration"
            )
        steps = int(np.ceil((t[-1] + self.settle_s) / scene.dt))
        forces = np.zeros((steps, 3))
        log: list[str] = []
        completed, reason = True, ""
        target = q[0]
        for k in range(steps):
            time = min((k + 1) * scene.dt, t[-1])
            target = joints.at(time)
            scene.step(target)
            forces[k] = scene.tool_force()
            if self.on_step is not None:
                self.on_step(k)
            check = check_hair_force(forces[k : k + 1], self.safety)
            if not check.passed:
                completed = False
                reason = f"hair_force {check.value:.3g} N > {check.limit:.3g} N at step {k} (t = {time:.3f} s)"
                log.append(f"abort: {reason}; arm holds its current target")
                forces = forces[: k + 1]
                break
        samples = int(np.searchsorted(t, min(len(forces) * scene.dt, t[-1]), side="right"))
        log.append(f"{len(forces)} MuJoCo steps of {scene.dt * 1000:.1f} ms, {samples} trajectory samples")
        return ExecutionResult(
            executor=self.name,
            completed=completed,
            samples_sent=samples,
            duration_s=len(forces) * scene.dt,
            aborted_reason=reason,
            log=log,
            data={"hair_force_n": forces, "final_target": target, "hair": scene.hair_strands()},
        )
