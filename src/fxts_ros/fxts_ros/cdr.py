"""The CDR layouts of the graph's four 10 kHz types, known here and nowhere else.

Every message a composed node publishes is serialised once, for the recorder and for outside
subscribers (:mod:`fxts_ros.intra`). ``rclpy.serialization.serialize_message`` converts a Python
message to its C struct field by field before Fast CDR encodes it: 4.5 us for a ``SegwayState``
here, against 0.6 us for one ``struct.pack`` (docs/performance.md), and four such messages go out
every step. The layouts below are plain CDR (XCDR1, little endian, as rmw_fastrtps writes it):
each primitive aligned to its size from the start of the body, a string as its ``uint32`` length
(with the terminating NUL) and bytes. They are checked against rclpy's own (de)serialiser on
random values (tests/foundation/test_cdr.py); padding bytes are zeros where Fast CDR leaves
whatever memory held, which no reader looks at.

Three directions, for the values of :mod:`fxts_ros.samples`: ``pack`` (sample -> bytes),
``unpack`` (bytes -> sample, for a raw DDS subscription) and ``to_msg``/``from_msg`` (for a reader
or a writer that works with message objects). Any other type is serialised by rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any, NamedTuple

from builtin_interfaces.msg import Time
from fxts_msgs.msg import ControllerStatus, SegwayState, VoltageCommand
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from fxts_ros.samples import ClockSample, CommandSample, StateSample, StatusSample

__all__ = ["LAYOUTS", "Layout", "clock_ns", "layout_of", "serializer", "stamp_ns"]

NS_PER_S = 1_000_000_000
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_HEADER = struct.Struct("<4siII")  # encapsulation, stamp.sec, stamp.nanosec, len(frame_id) + 1
_STAMP = struct.Struct("<iI")
_CLOCK = struct.Struct("<4siI")
_PADS = tuple(b"\x00" * n for n in range(8))

# What follows std_msgs/Header in each type; it starts 8-aligned (its first field is a uint64).
_STATE = struct.Struct("<QdddddB")  # step, p, v, theta, omega, u_applied, lockstep
_COMMAND = struct.Struct("<Qddd")  # step, u, u_l, u_m
_STATUS = struct.Struct("<QIB3xddddddB7xd")  # step, period, mode, h, dist, slack, u_l, u_m, u, qp_status, solve

_frames: dict[str, tuple[int, bytes]] = {}
"""``frame_id -> (its CDR length, its bytes with the NUL and the padding after)``: one frame, one entry."""


def _header(t_ns: int, frame_id: str) -> bytes:
    sec, nanosec = divmod(t_ns, NS_PER_S)
    frame = _frames.get(frame_id)
    if frame is None:
        text = frame_id.encode()
        # The body starts after the 4-byte encapsulation; sec, nanosec and the length take 12 bytes.
        frame = _frames[frame_id] = (len(text) + 1, text + b"\x00" + _PADS[-(12 + len(text) + 1) % 8])
    return _HEADER.pack(_ENCAPSULATION, sec, nanosec, frame[0]) + frame[1]


def _body_offset(data: bytes) -> tuple[int, str, int]:
    """``(t_ns, frame_id, offset of what follows the header)`` of a message that starts with one."""
    sec, nanosec, n = struct.unpack_from("<iII", data, 4)
    frame_id = data[16:16 + n - 1].decode()
    end = 16 + n
    return sec * NS_PER_S + nanosec, frame_id, end + (-(end - 4) % 8)


def stamp_ns(data: bytes) -> int:
    """The ``header.stamp`` (integer ns) of a serialised message whose first field is a Header."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * NS_PER_S + nanosec


def clock_ns(data: bytes) -> int:
    """The time (integer ns) of a serialised ``rosgraph_msgs/Clock``."""
    return stamp_ns(data)


def _whole(body: struct.Struct) -> Callable[[str], struct.Struct]:
    """``frame_id -> struct`` of a whole message (header and ``body``) in one format, compiled once
    per frame: one ``pack`` a message instead of three pieces joined."""
    cache: dict[str, struct.Struct] = {}

    def of(frame_id: str) -> struct.Struct:
        st = cache.get(frame_id)
        if st is None:
            n = len(frame_id.encode()) + 1
            pad = -(12 + n) % 8
            st = cache[frame_id] = struct.Struct(f"<4siII{n}s{pad}x" + body.format.lstrip("<"))
        return st

    return of


_STATE_OF, _COMMAND_OF, _STATUS_OF = _whole(_STATE), _whole(_COMMAND), _whole(_STATUS)
_ENCODED: dict[str, bytes] = {}


def _frame(frame_id: str) -> bytes:
    b = _ENCODED.get(frame_id)
    if b is None:
        b = _ENCODED[frame_id] = frame_id.encode()
    return b


# -- SegwayState --------------------------------------------------------------------------------
def _pack_state(s: StateSample) -> bytes:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    f = s.frame_id
    frame = _frame(f)
    return _STATE_OF(f).pack(_ENCAPSULATION, sec, nanosec, len(frame) + 1, frame,
                             s.step, s.p, s.v, s.theta, s.omega, s.u_applied, s.lockstep)


def _unpack_state(data: bytes) -> StateSample:
    t_ns, frame_id, at = _body_offset(data)
    step, p, v, theta, omega, u_applied, lockstep = _STATE.unpack_from(data, at)
    return StateSample(t_ns, step, p, v, theta, omega, u_applied, bool(lockstep), frame_id)


def _state_msg(s: StateSample) -> SegwayState:
    # Fresh objects, and values that are ours and of the right types: rosidl's checks are skipped.
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    header = Header(stamp=Time(sec=sec, nanosec=nanosec, check_fields=False), frame_id=s.frame_id, check_fields=False)
    return SegwayState(header=header, step=s.step, p=s.p, v=s.v, theta=s.theta, omega=s.omega,
                       u_applied=s.u_applied, lockstep=s.lockstep, check_fields=False)


def _state_sample(m: SegwayState) -> StateSample:
    st = m.header.stamp
    return StateSample(st.sec * NS_PER_S + st.nanosec, m.step, m.p, m.v, m.theta, m.omega, m.u_applied,
                       m.lockstep, m.header.frame_id)


# -- VoltageCommand -----------------------------------------------------------------------------
def _pack_command(s: CommandSample) -> bytes:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    f = s.frame_id
    frame = _frame(f)
    return _COMMAND_OF(f).pack(_ENCAPSULATION, sec, nanosec, len(frame) + 1, frame, s.step, s.u, s.u_l, s.u_m)


def _unpack_command(data: bytes) -> CommandSample:
    t_ns, frame_id, at = _body_offset(data)
    step, u, u_l, u_m = _COMMAND.unpack_from(data, at)
    return CommandSample(t_ns, step, u, u_l, u_m, frame_id)


def _command_msg(s: CommandSample) -> VoltageCommand:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    header = Header(stamp=Time(sec=sec, nanosec=nanosec, check_fields=False), frame_id=s.frame_id, check_fields=False)
    return VoltageCommand(header=header, step=s.step, u=s.u, u_l=s.u_l, u_m=s.u_m, check_fields=False)


def _command_sample(m: VoltageCommand) -> CommandSample:
    st = m.header.stamp
    return CommandSample(st.sec * NS_PER_S + st.nanosec, m.step, m.u, m.u_l, m.u_m, m.header.frame_id)


# -- ControllerStatus ---------------------------------------------------------------------------
def _pack_status(s: StatusSample) -> bytes:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    f = s.frame_id
    frame = _frame(f)
    return _STATUS_OF(f).pack(_ENCAPSULATION, sec, nanosec, len(frame) + 1, frame, s.step, s.period, s.mode, s.h,
                              s.dist_to_target, s.slack, s.u_l, s.u_m, s.u, s.qp_status, s.solve_time_s)


def _unpack_status(data: bytes) -> StatusSample:
    t_ns, frame_id, at = _body_offset(data)
    return StatusSample(t_ns, *_STATUS.unpack_from(data, at), frame_id)


def _status_msg(s: StatusSample) -> ControllerStatus:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    header = Header(stamp=Time(sec=sec, nanosec=nanosec, check_fields=False), frame_id=s.frame_id, check_fields=False)
    return ControllerStatus(header=header, step=s.step, period=s.period, mode=s.mode, h=s.h,
                            dist_to_target=s.dist_to_target, slack=s.slack, u_l=s.u_l, u_m=s.u_m, u=s.u,
                            qp_status=s.qp_status, solve_time_s=s.solve_time_s, check_fields=False)


def _status_sample(m: ControllerStatus) -> StatusSample:
    st = m.header.stamp
    return StatusSample(st.sec * NS_PER_S + st.nanosec, m.step, m.period, m.mode, m.h, m.dist_to_target, m.slack,
                        m.u_l, m.u_m, m.u, m.qp_status, m.solve_time_s, m.header.frame_id)


# -- Clock --------------------------------------------------------------------------------------
def _pack_clock(s: ClockSample) -> bytes:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    return _CLOCK.pack(_ENCAPSULATION, sec, nanosec)


def _unpack_clock(data: bytes) -> ClockSample:
    return ClockSample(clock_ns(data))


def _clock_msg(s: ClockSample) -> Clock:
    sec, nanosec = divmod(s.t_ns, NS_PER_S)
    return Clock(clock=Time(sec=sec, nanosec=nanosec, check_fields=False), check_fields=False)


def _clock_sample(m: Clock) -> ClockSample:
    return ClockSample(m.clock.sec * NS_PER_S + m.clock.nanosec)


class Layout(NamedTuple):
    """How one fast type moves: its sample class and the four conversions."""

    sample: type
    pack: Callable[[Any], bytes]
    unpack: Callable[[bytes], Any]
    to_msg: Callable[[Any], Any]
    from_msg: Callable[[Any], Any]


LAYOUTS: dict[Any, Layout] = {
    SegwayState: Layout(StateSample, _pack_state, _unpack_state, _state_msg, _state_sample),
    VoltageCommand: Layout(CommandSample, _pack_command, _unpack_command, _command_msg, _command_sample),
    ControllerStatus: Layout(StatusSample, _pack_status, _unpack_status, _status_msg, _status_sample),
    Clock: Layout(ClockSample, _pack_clock, _unpack_clock, _clock_msg, _clock_sample),
}


def layout_of(msg_type: Any) -> Layout | None:
    """The layout of a fast type, or None."""
    return LAYOUTS.get(msg_type)


def serializer(msg_type: Any) -> Callable[[Any], bytes]:
    """The fastest serialiser of messages of ``msg_type``: a layout above, or rclpy's."""
    layout = LAYOUTS.get(msg_type)
    if layout is None:
        return serialize_message
    pack, from_msg = layout.pack, layout.from_msg
    return lambda msg: pack(from_msg(msg))
