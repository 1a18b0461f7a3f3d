"""`XArmConfig`: the real arm's connection, streaming, watchdog and controller-limit settings; the modes.

`xarm_config_from_json` builds one from a JSON object (what `hairbot execute --arm-config FILE` reads), e.g.

    {"retreat_on_abort": false,
     "watchdog": {"max_tracking_error_rad": 0.026, "report_timeout_s": 0.4},
     "limits": {"collision_sensitivity": 4, "reduced_tcp_speed_mm_s": 200}}
"""

from __future__ import annotations

import dataclasses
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


def _fields(cls) -> dict:
    return {f.name: f for f in dataclasses.fields(cls)}


def _build(cls, doc: dict, where: str, nested: dict):
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(doc).__name__}")
    names = _fields(cls)
    unknown = sorted(set(doc) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(names)}")
    kwargs = {}
    for key, value in doc.items():
        if key in nested:
            kwargs[key] = None if value is None else _build(nested[key], value, f"{where}.{key}", {})
        elif key == "safe_pose_rad" and value is not None:
            kwargs[key] = tuple(float(v) for v in value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def xarm_config_from_json(doc: dict, ip: str = "") -> XArmConfig:
    """An XArmConfig from a JSON object of its fields (nested "watchdog" and "limits" objects; "limits": null
    leaves the controller's settings alone), with `ip` set; validated. Unknown keys raise ConfigError listing
    the valid ones."""
    config = _build(XArmConfig, doc, "arm config", {"watchdog": WatchdogConfig, "limits": ControllerLimitsConfig})
    if ip:
        config.ip = ip
    try:
        config.validate()
    except TypeError as exc:  # a string where a number belongs, ...
        raise ConfigError(f"arm config: a value has the wrong type ({exc})") from None
    return config
