"""The viewer's exceptions: a path it cannot show, a port it cannot serve on."""

from __future__ import annotations

from hairbot.errors import HairbotError


class ViewerError(HairbotError):
    """The viewer cannot show a path (not one of the kinds it reads, or unreadable)."""


class PortInUse(ViewerError):
    """The port asked for is taken on that host."""

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        super().__init__(f"port {port} on {host} is in use (another viewer?); pick another with --port")
