"""A simulated UFactory 850 controller that the real xarm-python-sdk talks to over TCP on the loopback.

- `protocol`: the wire format (command frames, feedback, report packets) and the register numbers.
- `controller`: `SimulatedController`, the mode/state machine and the joint model (first-order lag, limits,
  errors, emergency stop), with hooks to inject faults mid-stroke.
- `server`: `ControllerSimServer`, the TCP server on the SDK's fixed ports (502, 30001-30003).

`hairbot controller-sim` runs it in the foreground.
"""

from hairbot.robot.controller_sim.controller import ControllerConfig, ControllerLimits, SimulatedController
from hairbot.robot.controller_sim.server import ControllerSimError, ControllerSimServer

__all__ = ["ControllerConfig", "ControllerLimits", "ControllerSimError", "ControllerSimServer", "SimulatedController"]
