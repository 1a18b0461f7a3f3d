"""A stand-in for xarm-python-sdk's `XArmAPI`: records every call and answers with configurable return codes.

Its report stream is perfect: every registered report callback gets the latest angles (degrees, the SDK's
default unit) when registered and after every servo target, as if the arm tracked each target at once."""

from __future__ import annotations

import numpy as np


class FakeXArm:
    """Records every call; `codes` maps a method name to a return code, or to a function of the call count."""

    def __init__(self, angles_rad=None, codes=None, error_after_servo=None):
        self.calls: list[tuple[str, tuple, dict]] = []
        self.connected = False
        self.error_code = 0
        self.angles_rad = np.zeros(6) if angles_rad is None else np.asarray(angles_rad, float)
        self.codes = codes or {}
        self.error_after_servo = error_after_servo
        self.servo_count = 0
        self.clock = None
        self.servo_times: list[float] = []
        self.default_is_radian = False
        self.collision_sensitivity = 3
        self.reduced = {"mode": False, "tcp": 250.0, "joint": 3.14159}
        self.callbacks = []

    def _code(self, name):
        code = self.codes.get(name, 0)
        n = sum(1 for c in self.calls if c[0] == name)
        return code(n) if callable(code) else code

    def _record(self, name, *args, **kwargs):
        code = self._code(name)  # n = the number of earlier calls of this method
        self.calls.append((name, args, kwargs))
        return code

    def connect(self):
        self.calls.append(("connect", (), {}))
        self.connected = True

    def disconnect(self):
        self.calls.append(("disconnect", (), {}))
        self.connected = False

    def clean_error(self):
        return self._record("clean_error")

    def clean_warn(self):
        return self._record("clean_warn")

    def motion_enable(self, enable=True, servo_id=None):
        return self._record("motion_enable", enable=enable)

    def set_mode(self, mode=0):
        return self._record("set_mode", mode)

    def set_state(self, state=0):
        return self._record("set_state", state)

    def get_servo_angle(self, servo_id=None, is_radian=None):
        code = self._record("get_servo_angle", is_radian=is_radian)
        a = self.angles_rad if is_radian else np.degrees(self.angles_rad)
        return code, list(a) + [0.0]  # the SDK pads to 7 axes

    def set_servo_angle_j(self, angles, speed=None, mvacc=None, mvtime=None, is_radian=None):
        code = self._record("set_servo_angle_j", list(angles), is_radian=is_radian)
        self.servo_count += 1
        if self.clock is not None:
            self.servo_times.append(self.clock())
        if self.error_after_servo is not None and self.servo_count >= self.error_after_servo:
            self.error_code = 31  # e.g. a collision detected by the controller
        if code == 0:
            self.angles_rad = np.radians(np.asarray(angles, float)) if not is_radian else np.asarray(angles, float)
        self._report()
        return code

    def set_servo_angle(self, servo_id=None, angle=None, speed=None, mvacc=None, is_radian=None, wait=False):
        return self._record(
            "set_servo_angle", angle=list(angle), speed=speed, mvacc=mvacc, is_radian=is_radian, wait=wait
        )

    def _report(self):
        for callback in self.callbacks:
            callback(
                {
                    "joints": list(np.degrees(self.angles_rad)) + [0.0],
                    "error_code": self.error_code,
                    "warn_code": 0,
                    "state": 2,
                }
            )

    def register_report_callback(self, callback=None, **what):
        self.callbacks.append(callback)
        self._report()
        return True

    def release_report_callback(self, callback=None):
        self.callbacks.remove(callback)
        return True

    def set_collision_sensitivity(self, value, wait=True):
        code = self._record("set_collision_sensitivity", value)
        self.collision_sensitivity = value
        return code

    def set_reduced_max_tcp_speed(self, speed):
        self.reduced["tcp"] = speed
        return self._record("set_reduced_max_tcp_speed", speed)

    def set_reduced_max_joint_speed(self, speed, is_radian=None):
        self.reduced["joint"] = speed if is_radian else np.radians(speed)
        return self._record("set_reduced_max_joint_speed", speed, is_radian=is_radian)

    def set_reduced_mode(self, on):
        self.reduced["mode"] = bool(on)
        return self._record("set_reduced_mode", on)

    def get_reduced_states(self, is_radian=None):
        code = self._record("get_reduced_states", is_radian=is_radian)
        r = self.reduced
        joint = r["joint"] if is_radian else np.degrees(r["joint"])
        return code, [int(r["mode"]), [0] * 6, r["tcp"], joint, [0.0] * 14, 0, 0]

    def names(self):
        return [c[0] for c in self.calls]


class FakeClock:
    """A clock that moves only when `sleep` is called (seconds)."""

    def __init__(self):
        self.now = 0.0
        self.slept = 0.0

    def __call__(self):
        return self.now

    def sleep(self, dt):
        self.now += dt
        self.slept += dt
