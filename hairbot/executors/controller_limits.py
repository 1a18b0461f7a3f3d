"""The xArm controller's own limits: set from the config before any motion, read back, verified.

Our checks run on the plan; the controller's limits are the second, independent layer that still holds if our
software is wrong. Before the executor enables the motors it sets (xarm-python-sdk calls):

    set_collision_sensitivity(s)               1 (least) .. 5 (most sensitive); 0 would turn detection off
    set_reduced_max_tcp_speed(v_mm_s)          the TCP speed cap in reduced mode, mm/s
    set_reduced_max_joint_speed(w, is_radian=True)   the joint speed cap in reduced mode, rad/s
    set_reduced_mode(True)                     reduced mode on (the caps apply)

and reads them back: `get_reduced_states(is_radian=True)` (mode, TCP speed, joint speed) and the collision
sensitivity from the next report packet (`collision_sensitivity`, the only place the SDK exposes it). A value
that does not read back as set refuses the run. The controller's TCP is the flange unless a TCP offset is set
(we set none), so the TCP cap is compared with the planned flange speed: a trajectory faster than a cap is
refused before motion (the controller would stop it mid-stroke).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from hairbot.errors import ConfigError
from hairbot.robot import uf850_constants as uf850


@dataclass(kw_only=True)
class ControllerLimitsConfig:
    """The controller safety settings the executor sets before motion."""

    collision_sensitivity: int = 3
    """Collision detection sensitivity, 1 (least) .. 5 (most); UFactory's default is 3."""
    reduced_mode: bool = True
    """Run in reduced mode (the speed caps below apply)."""
    reduced_tcp_speed_mm_s: float = 300.0
    """TCP (flange) speed cap in reduced mode, mm/s."""
    reduced_joint_speed_deg_s: float = 90.0
    """Joint speed cap in reduced mode, deg/s (half the 850's 180 deg/s, as the planner's default fraction)."""
    readback_timeout_s: float = 1.0
    """How long to wait for a report packet carrying the new collision sensitivity, s."""

    def validate(self) -> None:
        """Raise ConfigError unless every setting is in its range."""
        if not (isinstance(self.collision_sensitivity, int) and 1 <= self.collision_sensitivity <= 5):
            raise ConfigError(
                "ControllerLimitsConfig.collision_sensitivity: expected an integer 1..5 (0 turns collision "
                f"detection off), got {self.collision_sensitivity!r}"
            )
        if not (0 < self.reduced_tcp_speed_mm_s <= 1000):
            raise ConfigError(
                f"ControllerLimitsConfig.reduced_tcp_speed_mm_s: expected in (0, 1000] mm/s, got "
                f"{self.reduced_tcp_speed_mm_s!r}"
            )
        if not (0 < self.reduced_joint_speed_deg_s <= 180):
            raise ConfigError(
                f"ControllerLimitsConfig.reduced_joint_speed_deg_s: expected in (0, 180] deg/s, got "
                f"{self.reduced_joint_speed_deg_s!r}"
            )
        if not (0 < self.readback_timeout_s <= 10):
            raise ConfigError(
                f"ControllerLimitsConfig.readback_timeout_s: expected in (0, 10] s, got {self.readback_timeout_s!r}"
            )


class LimitsNotVerified(Exception):
    """A limit could not be set or did not read back (message: which, expected, read)."""


def trajectory_speeds(q: np.ndarray, rate_hz: float) -> tuple[float, float]:
    """Peak flange speed (mm/s) and peak joint speed (deg/s) of joint samples q [T, 6] rad at rate_hz."""
    q = np.asarray(q, dtype=np.float64)
    flange_mm = uf850.dh_flange_pose(q)[:, :3, 3] * 1000.0  # [T, 3] mm, base frame
    tcp = float(np.linalg.norm(np.diff(flange_mm, axis=0), axis=1).max(initial=0.0)) * rate_hz
    joint = float(np.degrees(np.abs(np.diff(q, axis=0)).max(initial=0.0))) * rate_hz
    return tcp, joint


def check_trajectory_against_caps(config: ControllerLimitsConfig, q: np.ndarray, rate_hz: float) -> None:
    """Raise LimitsNotVerified if the trajectory is faster than a reduced-mode cap (it would be stopped)."""
    if not config.reduced_mode:
        return
    tcp, joint = trajectory_speeds(q, rate_hz)
    if tcp > config.reduced_tcp_speed_mm_s:
        raise LimitsNotVerified(
            f"the trajectory's flange speed {tcp:.0f} mm/s exceeds the controller's reduced TCP speed cap "
            f"{config.reduced_tcp_speed_mm_s:g} mm/s; slow the plan or raise the cap"
        )
    if joint > config.reduced_joint_speed_deg_s:
        raise LimitsNotVerified(
            f"the trajectory's joint speed {joint:.1f} deg/s exceeds the controller's reduced joint speed cap "
            f"{config.reduced_joint_speed_deg_s:g} deg/s; slow the plan or raise the cap"
        )


def apply_controller_limits(
    sdk: Any,
    config: ControllerLimitsConfig,
    call: Callable[..., Any],
    sleep: Callable[[float], None] = time.sleep,
) -> dict:
    """Set the limits through `call(name, *args, **kwargs)` (the executor's checked SDK call), read them back
    and compare -> the values read. Raises LimitsNotVerified naming the first mismatch."""
    config.validate()
    call("set_collision_sensitivity", config.collision_sensitivity)
    call("set_reduced_max_tcp_speed", float(config.reduced_tcp_speed_mm_s))
    call("set_reduced_max_joint_speed", math.radians(config.reduced_joint_speed_deg_s), is_radian=True)
    call("set_reduced_mode", bool(config.reduced_mode))
    _, states = call("get_reduced_states", is_radian=True)
    read = {
        "reduced_mode": bool(states[0]),
        "reduced_tcp_speed_mm_s": float(states[2]),
        "reduced_joint_speed_deg_s": math.degrees(float(states[3])),
    }
    deadline = time.monotonic() + config.readback_timeout_s  # the sensitivity arrives with the next report
    while getattr(sdk, "collision_sensitivity", None) != config.collision_sensitivity and time.monotonic() < deadline:
        sleep(0.01)
    read["collision_sensitivity"] = getattr(sdk, "collision_sensitivity", None)
    expected = {
        "collision_sensitivity": config.collision_sensitivity,
        "reduced_mode": bool(config.reduced_mode),
        "reduced_tcp_speed_mm_s": float(config.reduced_tcp_speed_mm_s),
        "reduced_joint_speed_deg_s": float(config.reduced_joint_speed_deg_s),
    }
    for name, want in expected.items():
        got = read[name]
        if isinstance(want, float):  # float32 on the wire
            same = got is not None and abs(got - want) <= 1e-3 * max(1.0, abs(want))
        else:
            same = got == want
        if not same:
            raise LimitsNotVerified(f"controller limit {name}: set {want!r}, read back {got!r}")
    return read
