"""`ControllerSimServer`: the simulated controller on TCP, at the ports xarm-python-sdk connects to.

    with ControllerSimServer() as server:          # 127.0.0.1:502 commands, :30001-30003 reports
        arm = XArmAPI("127.0.0.1")                 # the real, unmodified SDK
        ...
        server.controller.inject_error(31)         # test hooks: see SimulatedController
        server.drop_clients()                      # the cable is pulled

The SDK's ports are fixed (`XCONF.SocketConf`, no client option picks others), so an SDK client needs the real
ports, and binding 502 needs root. `port_offset` shifts every port (for other clients, or to run two servers);
the SDK cannot follow it. One thread per listener and per connection; every socket operation has a timeout and
`stop()` joins every thread, so nothing outlives the server.
"""

from __future__ import annotations

import select
import socket
import threading
import time

from hairbot.errors import HairbotError
from hairbot.robot.controller_sim.controller import SimulatedController
from hairbot.robot.controller_sim.protocol import (
    COMMAND_PORT,
    FEEDBACK_MOTION_FINISH,
    REPORT_SIZES,
    Reg,
    Request,
    encode_feedback,
    encode_response,
    report_packet,
    split_requests,
)

POLL_S = 0.05
"""How often blocked threads look at the stop flag, s."""
HEARTBEAT_REGISTER = 0
"""The SDK's heartbeat frame (comm/socket_port.py HeartBeatThread) carries register 0."""
SEND_TIMEOUT_S = 1.0
"""A send that cannot complete in this long drops the connection."""


class ControllerSimError(HairbotError):
    """The simulated controller could not start (a port is taken, or needs root)."""


class _Connection:
    """One accepted client socket, with a send lock (responses and feedback share the command socket)."""

    def __init__(self, sock: socket.socket, port: int):
        self.sock = sock
        self.port = port
        self.feedback_type = 0
        self._lock = threading.Lock()
        self.open = True

    def send(self, data: bytes) -> bool:
        with self._lock:
            if not self.open:
                return False
            try:
                self.sock.sendall(data)
                return True
            except OSError:
                self.open = False
                return False

    def close(self) -> None:
        self.open = False
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


class ControllerSimServer:
    """Serves a `SimulatedController` on the command port and the three report ports."""

    def __init__(self, controller: SimulatedController | None = None, host: str = "127.0.0.1", port_offset: int = 0):
        self.controller = controller or SimulatedController()
        self.host = host
        self.ports = {"command": COMMAND_PORT + port_offset}
        self.ports.update({f"report_{p}": p + port_offset for p in REPORT_SIZES})
        self._sizes = {p + port_offset: size for p, size in REPORT_SIZES.items()}
        self._stop = threading.Event()
        self._listeners: list[socket.socket] = []
        self._threads: list[threading.Thread] = []
        self._clients: list[_Connection] = []
        self._clients_lock = threading.Lock()

    # -- life cycle --------------------------------------------------------------------------------------------
    def start(self) -> "ControllerSimServer":
        try:
            for port in self.ports.values():
                sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self._listeners.append(sock)
                sock.bind((self.host, port))
                sock.listen(4)
                sock.settimeout(POLL_S)
        except OSError as exc:
            self._close_listeners()
            hint = "ports below 1024 need root; " if port < 1024 else ""
            raise ControllerSimError(
                f"controller-sim: cannot listen on {self.host}:{port} ({exc.strerror or exc}); {hint}"
                "is another controller (or controller-sim) using it?"
            ) from None
        for sock in self._listeners:
            self._spawn(self._accept_loop, sock, f"controller-sim accept {sock.getsockname()[1]}")
        return self

    def stop(self) -> None:
        """Close every socket and join every thread (each wakes within POLL_S)."""
        self._stop.set()
        self.drop_clients()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._close_listeners()
        self._threads = [t for t in self._threads if t.is_alive()]

    def __enter__(self) -> "ControllerSimServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def drop_clients(self) -> None:
        """Close every client connection now (as a pulled cable or a controller reboot would); keep listening."""
        with self._clients_lock:
            clients, self._clients = self._clients, []
        for conn in clients:
            conn.close()

    @property
    def client_count(self) -> int:
        with self._clients_lock:
            return len(self._clients)

    def describe(self) -> str:
        ports = sorted(self.ports.values())
        return f"xArm controller simulator listening on {self.host}: commands {ports[0]}, reports {ports[1:]}"

    # -- threads -----------------------------------------------------------------------------------------------
    def _spawn(self, target, arg, name: str) -> None:
        thread = threading.Thread(target=target, args=(arg,), name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _close_listeners(self) -> None:
        for sock in self._listeners:
            sock.close()
        self._listeners = []

    def _accept_loop(self, listener: socket.socket) -> None:
        port = listener.getsockname()[1]
        while not self._stop.is_set():
            try:
                sock, _ = listener.accept()
            except (socket.timeout, BlockingIOError):
                continue
            except OSError:
                return  # closed by stop()
            sock.settimeout(SEND_TIMEOUT_S)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = _Connection(sock, port)
            with self._clients_lock:
                self._clients.append(conn)
            self._threads = [t for t in self._threads if t.is_alive()]
            if port == self.ports["command"]:
                self._spawn(self._command_loop, conn, f"controller-sim commands {port}")
            else:
                self._spawn(self._report_loop, conn, f"controller-sim reports {port}")

    def _command_loop(self, conn: _Connection) -> None:
        buffer = b""
        try:
            while not self._stop.is_set() and conn.open:
                readable, _, _ = select.select([conn.sock], [], [], POLL_S)
                if not readable:
                    continue
                data = conn.sock.recv(4096)
                if not data:
                    break
                requests, buffer = split_requests(buffer + data)
                for request in requests:
                    if not self._answer(conn, request):
                        return
        except (OSError, ValueError):
            pass  # closed under us (drop_clients) or a malformed frame: drop the connection
        finally:
            conn.close()
            self.controller.on_disconnect()

    def _answer(self, conn: _Connection, request: Request) -> bool:
        if request.register == HEARTBEAT_REGISTER:
            return True  # the SDK's optional heartbeat (enable_heartbeat=True): no reply
        if request.register == Reg.SET_FEEDBACK_TYPE and request.params:
            conn.feedback_type = request.params[0]
        feedback = None
        if request.register == Reg.MOVE_JOINT and conn.feedback_type & FEEDBACK_MOTION_FINISH:

            def feedback(code: int, request=request) -> None:
                status = self.controller.status_byte()
                conn.send(encode_feedback(request.trans_id, request.prot_id, request.register, status, code, _us()))

        if request.register == Reg.FEEDBACK_CHECK and conn.feedback_type & FEEDBACK_MOTION_FINISH:

            def feedback(code: int, request=request) -> None:
                status = self.controller.status_byte()
                conn.send(encode_feedback(request.trans_id, request.prot_id, request.register, status, code, _us()))

        status, payload = self.controller.handle(request, feedback)
        sent = conn.send(encode_response(request, status, payload))
        if (
            request.register == Reg.FEEDBACK_CHECK
            and feedback is not None
            and not self.controller.when_moves_done(feedback)
        ):
            feedback(0)  # nothing queued: every task is finished
        return sent

    def _report_loop(self, conn: _Connection) -> None:
        size = self._sizes[conn.port]
        period = self.controller.config.report_period_s
        try:
            while not self._stop.is_set() and conn.open:
                if not self.controller.reports_paused:
                    if not conn.send(report_packet(self.controller.report_fields(), size)):
                        break
                self._stop.wait(period)
        finally:
            conn.close()


def _us() -> int:
    return int(time.monotonic() * 1e6)
