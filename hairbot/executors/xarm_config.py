"""`XArmConfig`: the real arm's connection, streaming, watchdog and controller-limit settings; the modes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError
from hairbot.executors.controller_limits import ControllerLimitsConfig
from hairbot.executors.watchdog import WatchdogConfig
from hairbot.robot import uf850_constants as uf850


@dataclass(kw_only=True)
class XArmConfig:
    """Connection and streaming settings of the real arm."""

    ip: str = ""
    """Controller IP address (required unless an SDK object is injected)."""
    start_tolerance_rad: float = math.radians(0.5)
    """The measured joint angles must match the trajectory's first sample within this (else: refuse)."""
    retreat_on_abort: bool = True
    """After an abort, try to move slowly (controller-planned) to the safe pose."""
    safe_pose_rad: tuple[float, ...] | None = None
    """Where to go on abort (6 joint angles, rad); None: the trajectory's first sample."""
    safe_speed_deg_s: float = 10.0
    """Joint speed of the move to the safe pose."""
    safe_acc_deg_s2: float = 100.0
    """Joint acceleration of the move to the safe pose."""
    settle_s: float = 0.1
    """Pause after set_mode/set_state (UFactory's examples wait before streaming)."""
    max_lateness_s: float = 0.05
    """Abort if the stream falls this far behind the trajectory clock."""
    min_send_interval_fraction: float = 0.5
    """Two targets are never sent closer than this fraction of the sample period (no catch-up bursts)."""
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    """Thresholds of the streaming watchdog."""
    limits: ControllerLimitsConfig | None = field(default_factory=ControllerLimitsConfig)
    """Controller limits set and verified before motion; None leaves the controller's settings alone."""

    def validate(self) -> None:
        if not (0 < self.start_tolerance_rad < 0.2):
            raise ConfigError(f"XArmConfig.start_tolerance_rad: expected in (0, 0.2), got {self.start_tolerance_rad}")
        if self.safe_pose_rad is not None:
            pose = np.asarray(self.safe_pose_rad, float)
            if pose.shape != (6,) or (pose < uf850.JOINT_LOWER).any() or (pose > uf850.JOINT_UPPER).any():
                raise ConfigError(
                    f"XArmConfig.safe_pose_rad: expected 6 angles inside the joint limits, got {self.safe_pose_rad!r}"
                )
        if not (0 < self.safe_speed_deg_s <= 30):
            raise ConfigError(f"XArmConfig.safe_speed_deg_s: expected in (0, 30], got {self.safe_speed_deg_s}")
        if not (0 < self.safe_acc_deg_s2 <= 500):
            raise ConfigError(f"XArmConfig.safe_acc_deg_s2: expected in (0, 500], got {self.safe_acc_deg_s2}")
        if not (0 <= self.settle_s <= 2):
            raise ConfigError(f"XArmConfig.settle_s: expected in [0, 2] s, got {self.settle_s}")
        if not (0 < self.max_lateness_s <= 1):
            raise ConfigError(f"XArmConfig.max_lateness_s: expected in (0, 1] s, got {self.max_lateness_s}")
        if not (0 <= self.min_send_interval_fraction <= 1):
            raise ConfigError(
                f"XArmConfig.min_send_interval_fraction: expected in [0, 1], got {self.min_send_interval_fraction}"
            )
        self.watchdog.validate()
        if self.limits is not None:
            self.limits.validate()


POSITION_MODE = 0
"""xArm controller mode 0: position control, the controller plans moves (`set_servo_angle`)."""
SERVO_MODE = 1
"""xArm controller mode 1: servo motion, joint targets streamed with `set_servo_angle_j`."""
