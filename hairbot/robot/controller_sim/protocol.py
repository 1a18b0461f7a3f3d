"""The wire format of the xArm controller, as xarm-python-sdk 1.18.4 speaks it (our own encoder/decoder).

Read from the SDK's client side (`xarm/core/wrapper/uxbus_cmd_tcp.py`, `xarm/core/comm/base.py`,
`xarm/x3/base.py` report handlers, `xarm/x3/report.py` field layout, `xarm/core/config/x_config.py` numbers).

Command port 502, "private Modbus-TCP": big-endian integers, little-endian float32.

    request   trans_id u16 | prot_id u16 (2, or 3 once the SDK sees firmware >= 1.8.6) | length u16 = 1 + n
              | register u8 | n bytes of parameters
    response  trans_id u16 | prot_id u16 (echoed) | length u16 = 2 + n | register u8 | status u8 | n bytes
    feedback  (unsolicited, firmware >= 2.0.102) trans_id of the finished command | prot_id | length u16
              | 0xFF | status | type u8 | register u8 | task id u16 | code u8 | time us u64

The status byte: 0x40 the controller has an error, 0x20 a warning, 0x10 the arm is not ready to move
(stopped, or motors off), 0x08 the command was invalid / failed.

Report ports: 30001 (normal), 30002 (rich, the SDK default), 30003 (real-time); the controller pushes a
fixed-size packet, `u32 size` first, every period. The three share one layout (`report_packet`); a port sends
its first `REPORT_SIZES[port]` bytes. Port 30000 (the 250 Hz real-time stream with its own layout) is not used
by the SDK's report types and is not served.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

COMMAND_PORT = 502
"""TCP command port. [SDK] XCONF.SocketConf.TCP_CONTROL_PORT"""
REPORT_NORMAL_PORT = 30001
REPORT_RICH_PORT = 30002
REPORT_REAL_PORT = 30003
"""Report ports. [SDK] XCONF.SocketConf.TCP_REPORT_NORM_PORT / _RICH_PORT / _REAL_PORT"""
REPORT_SIZES = {REPORT_REAL_PORT: 87, REPORT_NORMAL_PORT: 145, REPORT_RICH_PORT: 245}
"""Bytes per report packet on each port: the fields up to the torques (real), the gravity direction
(normal) and the servo codes (rich): the shortest packets the SDK's report handlers read in full."""

HEADER = struct.Struct(">HHHB")
"""trans_id, prot_id, length, register."""
FEEDBACK_UNIT = 0xFF
"""Unit byte of an unsolicited feedback packet (the SDK routes these to its feedback queue)."""


class Reg:
    """The registers (function codes) we answer. [SDK] XCONF.UxbusReg"""

    GET_VERSION = 1
    GET_ROBOT_SN = 2
    MOTION_EN = 11
    SET_STATE = 12
    GET_STATE = 13
    GET_CMDNUM = 14
    GET_ERROR = 15
    CLEAN_ERR = 16
    CLEAN_WAR = 17
    SET_MODE = 19
    MOVE_JOINT = 23
    MOVE_SERVOJ = 29
    SET_COLLIS_SENS = 37
    GET_TCP_POSE = 41
    GET_JOINT_POS = 42
    SET_REDUCED_TRSV = 47
    SET_REDUCED_P2PV = 48
    GET_REDUCED_MODE = 49
    SET_REDUCED_MODE = 50
    GET_REDUCED_STATE = 53
    FEEDBACK_CHECK = 253
    SET_FEEDBACK_TYPE = 254


class Status:
    """Bits of a response's status byte. [SDK] UxbusCmdTcp.check_private_protocol"""

    INVALID = 0x08
    NOT_READY = 0x10
    WARN = 0x20
    ERROR = 0x40


FEEDBACK_MOTION_FINISH = 2
"""Feedback type bit: report when a motion command has finished. [SDK] XCONF.FeedbackType.MOTION_FINISH"""


@dataclass(frozen=True)
class Request:
    """One decoded command."""

    trans_id: int
    prot_id: int
    register: int
    params: bytes


def split_requests(buffer: bytes) -> tuple[list[Request], bytes]:
    """Complete requests at the start of `buffer` -> (requests, the unconsumed rest)."""
    out = []
    while len(buffer) >= 6:
        length = struct.unpack_from(">H", buffer, 4)[0]
        end = 6 + length
        if length < 1 or len(buffer) < end:
            break
        trans_id, prot_id, _, register = HEADER.unpack_from(buffer)
        out.append(Request(trans_id, prot_id, register, bytes(buffer[7:end])))
        buffer = buffer[end:]
    return out, buffer


def encode_response(request: Request, status: int, payload: bytes = b"") -> bytes:
    header = HEADER.pack(request.trans_id, request.prot_id, 2 + len(payload), request.register)
    return header + bytes([status]) + payload


def encode_feedback(trans_id: int, prot_id: int, register: int, status: int, code: int, time_us: int) -> bytes:
    """A MOTION_FINISH feedback for the command `trans_id` (code 0 done, 1 failed, 2 discarded)."""
    body = bytes([status, FEEDBACK_MOTION_FINISH, register]) + struct.pack(">HBQ", 0, code, time_us)
    return HEADER.pack(trans_id, prot_id, 1 + len(body), FEEDBACK_UNIT) + body


def floats(values, count: int) -> bytes:
    """`count` float32, little-endian (padded with zeros)."""
    values = list(values)[:count]
    return struct.pack(f"<{count}f", *(values + [0.0] * (count - len(values))))


def parse_floats(data: bytes, count: int) -> list[float]:
    if len(data) < 4 * count:
        raise ValueError(f"expected {4 * count} bytes of float32 parameters, got {len(data)}")
    return list(struct.unpack_from(f"<{count}f", data))


@dataclass(frozen=True)
class ReportFields:
    """What one report packet says (angles rad, tcp pose mm + rad)."""

    state: int
    mode: int
    cmd_num: int
    angles_rad: tuple[float, ...]  # [7]
    tcp_pose: tuple[float, ...]  # [6] x, y, z mm; roll, pitch, yaw rad
    motors_enabled: bool
    error_code: int
    warn_code: int
    robot_type: int
    axis: int
    collision_sensitivity: int = 3


def report_packet(f: ReportFields, size: int) -> bytes:
    """The first `size` bytes of a report packet (layout: `xarm/x3/report.py` _Report30002DataStructure)."""
    motors = 0xFF if f.motors_enabled else 0x00  # brake released / motor enabled bit per joint
    body = bytes([(f.mode << 4) | (f.state & 0x0F)]) + struct.pack(">H", f.cmd_num)
    body += floats(f.angles_rad, 7) + floats(f.tcp_pose, 6) + floats([], 7)  # torques: not modelled
    body += bytes([motors, motors, f.error_code, f.warn_code])
    body += floats([], 6) + floats([], 4)  # tcp offset, tcp payload
    body += bytes([f.collision_sensitivity, 3])  # collision and teaching sensitivity (0..5)
    body += floats([0.0, 0.0, -1.0], 3)  # gravity direction
    body += bytes([f.robot_type, f.axis, 0, 0, 0, 0])  # type, axis, master/slave id, motor tid/fid
    body += b"\0" * 30  # version string (the SDK reads it from GET_VERSION)
    body += floats([1000.0, 1.0, 50000.0, 0.1, 1000.0], 5)  # tcp jerk, min/max acc, min/max speed (mm)
    body += floats([20.0, 0.01, 20.0, 0.0001, 3.14159265], 5)  # joint jerk, min/max acc, min/max speed (rad)
    body += floats([2.3, 2.7], 2)  # rotation jerk, max rotation acc
    body += bytes(16)  # servo status/error codes, tool gpio codes
    packet = struct.pack(">I", size) + body
    if len(packet) < size:
        raise ValueError(f"report_packet: {size} bytes asked, the layout has {len(packet)}")
    return packet[:size]
