"""Serialise the graph's four 10 kHz message types to CDR with one precompiled ``struct`` each.

Every message a composed node publishes is serialised once, for the recorder and for outside
subscribers (:mod:`fxts_ros.intra`). ``rclpy.serialization.serialize_message`` converts the
Python message to its C struct field by field before Fast CDR encodes it: 4.5 us for a
``SegwayState`` here, against 0.6 us for one ``struct.pack`` (docs/performance.md), and four such
messages go out every step. The layouts below are plain CDR (XCDR1, little endian, as rmw_fastrtps
writes it): each primitive aligned to its size from the start of the body, a string as its
``uint32`` length (with the terminating NUL) and bytes. They are checked against rclpy's own
deserialiser on random values (tests/foundation/test_cdr.py); padding bytes are zeros where Fast
CDR leaves whatever memory held, which no reader looks at. Any other type falls back to rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from builtin_interfaces.msg import Time
from fxts_msgs.msg import ControllerStatus, SegwayState, VoltageCommand
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

__all__ = ["serializer"]

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_HEADER = struct.Struct("<4siII")  # encapsulation, stamp.sec, stamp.nanosec, len(frame_id) + 1
_CLOCK = struct.Struct("<4siI")
_PADS = tuple(b"\x00" * n for n in range(8))

# What follows std_msgs/Header in each type; it starts 8-aligned (its first field is a uint64).
_STATE = struct.Struct("<QdddddB")  # step, p, v, theta, omega, u_applied, lockstep
_COMMAND = struct.Struct("<Qddd")  # step, u, u_l, u_m
_STATUS = struct.Struct("<QIB3xddddddB7xd")  # step, period, mode, h, dist, slack, u_l, u_m, u, qp_status, solve


def _header(stamp: Time, frame_id: str) -> bytes:
    text = frame_id.encode()
    # The body starts after the 4-byte encapsulation; sec, nanosec and the length take 12 bytes.
    pad = _PADS[-(12 + len(text) + 1) % 8]
    return _HEADER.pack(_ENCAPSULATION, stamp.sec, stamp.nanosec, len(text) + 1) + text + b"\x00" + pad


def _state(m: SegwayState) -> bytes:
    h = m.header
    return _header(h.stamp, h.frame_id) + _STATE.pack(m.step, m.p, m.v, m.theta, m.omega, m.u_applied, m.lockstep)


def _command(m: VoltageCommand) -> bytes:
    h = m.header
    return _header(h.stamp, h.frame_id) + _COMMAND.pack(m.step, m.u, m.u_l, m.u_m)


def _status(m: ControllerStatus) -> bytes:
    h = m.header
    return _header(h.stamp, h.frame_id) + _STATUS.pack(
        m.step, m.period, m.mode, m.h, m.dist_to_target, m.slack, m.u_l, m.u_m, m.u, m.qp_status, m.solve_time_s)


def _clock(m: Clock) -> bytes:
    c = m.clock
    return _CLOCK.pack(_ENCAPSULATION, c.sec, c.nanosec)


_FAST: dict[Any, Callable[[Any], bytes]] = {
    SegwayState: _state, VoltageCommand: _command, ControllerStatus: _status, Clock: _clock,
}


def serializer(msg_type: Any) -> Callable[[Any], bytes]:
    """The fastest serialiser of ``msg_type``: a layout above, or rclpy's."""
    return _FAST.get(msg_type, serialize_message)
