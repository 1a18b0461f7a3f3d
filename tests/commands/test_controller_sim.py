"""`hairbot controller-sim --fault`: parsing, and each fault firing at its servo target (no network)."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.commands.controller_sim import install_faults, parse_fault
from hairbot.errors import ConfigError
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.controller_sim import ControllerConfig, SimulatedController
from hairbot.robot.controller_sim.protocol import Reg, Request, floats


@pytest.mark.parametrize("text", ["stuck", "stuck:10", "stuck:10:7", "error:0:31", "stall:5:1", "boom:3", "drop:x"])
def test_bad_faults_are_one_line_errors(text):
    with pytest.raises(ConfigError) as info:
        parse_fault(text)
    assert "\n" not in str(info.value) and "--fault" in str(info.value)


class _Server:
    def __init__(self, controller):
        self.controller = controller
        self.dropped = 0

    def drop_clients(self):
        self.dropped += 1


def test_faults_fire_at_their_servo_target():
    now = [0.0]
    controller = SimulatedController(ControllerConfig(), clock=lambda: now[0])
    server = _Server(controller)
    faults = [parse_fault(t) for t in ("stuck:2:1", "stall:3", "drop:4", "error:5:31")]
    assert faults[0] == ("stuck", 2, 1) and faults[1] == ("stall", 3, None)
    install_faults(server, faults)

    def send(register, params=b""):
        return controller.handle(Request(1, 2, register, bytes(params)))

    send(Reg.MOTION_EN, [8, 1])
    send(Reg.SET_MODE, [1])
    send(Reg.SET_STATE, [0])
    q = np.array(uf850.HOME_Q)
    for k in range(1, 6):
        now[0] += 0.01
        send(Reg.MOVE_SERVOJ, floats(q + 0.002 * k, 7) + floats([], 3))
        if k == 2:
            assert not controller.reports_paused
            stuck_at = controller.q[0]
        if k == 3:
            assert controller.reports_paused and server.dropped == 0
        if k == 4:
            assert server.dropped == 1 and controller.error_code == 0
    now[0] += 0.1
    controller.advance()
    assert controller.error_code == 31
    assert controller.q[0] == stuck_at and stuck_at - q[0] < 0.002  # joint 1 stopped where it was at target 2
    assert 0.003 < controller.q[1] - q[1] < 0.010  # joint 2 followed (with the lag) until the error stopped it
    held = controller.q.copy()
    now[0] += 0.1
    controller.advance()
    np.testing.assert_array_equal(controller.q, held)
