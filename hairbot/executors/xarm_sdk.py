"""xarm-python-sdk plumbing: what its return codes and the controller's codes mean, and keeping it quiet.

The SDK prints to stdout (its version on import, the robot at connect, some state changes) and logs to a
stdout handler. `quiet_sdk()` sends all of it to the Python logger `hairbot.xarm_sdk` instead (silent unless
the application configures logging): the import runs with stdout redirected, and the SDK modules' `print` and
log handlers are replaced by ones that write to that logger.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys
from typing import Any

SDK_LOGGER = logging.getLogger("hairbot.xarm_sdk")
"""Where the SDK's prints and log records go (a NullHandler: silent unless the application logs)."""
SDK_LOGGER.addHandler(logging.NullHandler())

API_CODES = {
    -1: "not connected to the controller",
    -2: "the arm is not ready (motors off or not set to a state)",
    -8: "a joint target is out of range (SDK check)",
    -9: "the arm is stopped (emergency stop or state 4)",
    1: "the controller has an error",
    2: "the controller has a warning",
    3: "no reply from the controller in time",
    8: "could not send to the controller (connection lost)",
    9: "the arm is not ready to move (stopped, or the motors are off)",
    10: "the controller rejected the command",
    100: "timed out waiting for the motion to finish",
}
"""What the SDK's return codes mean (xarm/x3/code.py APIState and XCONF.UxbusState, whose notes are brief)."""


def describe_controller_code(error: int = 0, warn: int = 0) -> str:
    """'C31 Collision Caused Abnormal Current' (an error), 'W11 Current controller cache is full' (a warning):
    the code and the SDK's title for it (xarm/core/config/x_code.py)."""
    try:
        from xarm.core.config.x_code import ControllerErrorCodeMap, ControllerWarnCodeMap
    except ImportError:  # the SDK is not installed (tests with a fake)
        ControllerErrorCodeMap = ControllerWarnCodeMap = {}
    parts = []
    for letter, code, table in (("C", error, ControllerErrorCodeMap), ("W", warn, ControllerWarnCodeMap)):
        if code:
            title = table.get(code, table.get("other", {})).get("en", {}).get("title", "unknown code")
            parts.append(f"{letter}{code} {title}")
    return "; ".join(parts) or "no controller error or warning"


def describe_code(code: int) -> str:
    """What an SDK return code means, in a few words."""
    return API_CODES.get(code, "see the xArm SDK's API codes")


class _SdkPrint:
    """Stands in for `print` inside the SDK's modules: one log record per call."""

    def __call__(self, *args, sep=" ", end="\n", file=None, flush=False) -> None:
        SDK_LOGGER.info(sep.join(str(a) for a in args))


class _ToSdkLogger(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        SDK_LOGGER.handle(record)


_quiet_done = False


def quiet_sdk() -> None:
    """Import xarm-python-sdk with stdout redirected and send its prints and logs to SDK_LOGGER (idempotent)."""
    global _quiet_done
    if _quiet_done:
        return
    with contextlib.redirect_stdout(io.StringIO()):
        import xarm.wrapper  # noqa: F401  (prints SDK_VERSION at import)
    from xarm.core.utils import log as sdk_log

    for sdk_logger in (sdk_log.logger, sdk_log.origin_logger):
        sdk_logger.handlers = [_ToSdkLogger()]
        sdk_logger.propagate = False
    for name, module in list(sys.modules.items()):
        if name == "xarm" or name.startswith("xarm."):
            module.print = _SdkPrint()
    _quiet_done = True


def _default_sdk_factory(ip: str) -> Any:
    quiet_sdk()
    from xarm.wrapper import XArmAPI

    # do_not_open: we call connect() ourselves and check it; is_radian=False is the SDK default, stated here.
    return XArmAPI(ip, is_radian=False, do_not_open=True)
