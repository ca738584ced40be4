"""Plain-Python CDR parsers of the two variable-length messages the summary reads (ROS-free).

``diagnostic_msgs/msg/DiagnosticArray`` (every node's ``/diagnostics``, about a message a second
per node) and ``fxts_msgs/msg/PlannerReference`` (one plan a period): their generic decoder
(``mcap_ros2``) takes about 2 ms a message, this about 30 us. The layout is plain CDR (XCDR1,
little endian, each primitive aligned to its size from the start of the body, strings and
sequences as a ``uint32`` count then their elements). :func:`parser_for` gives a parser only when
the bag's schema declares exactly the fields below; anything else goes to the generic decoder.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

__all__ = ["first_status_name", "parser_for", "sections"]

_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")


class _Reader:
    __slots__ = ("buf", "pos", "base")

    def __init__(self, buf: bytes, start: int) -> None:
        self.buf, self.base, self.pos = buf, start + 4, start + 4  # after the encapsulation

    def align(self, n: int) -> None:
        off = (self.pos - self.base) % n
        if off:
            self.pos += n - off

    def u32(self) -> int:
        self.align(4)
        (v,) = _U32.unpack_from(self.buf, self.pos)
        self.pos += 4
        return v

    def fmt(self, f: struct.Struct, align: int) -> tuple[Any, ...]:
        self.align(align)
        v = f.unpack_from(self.buf, self.pos)
        self.pos += f.size
        return v

    def string(self) -> str:
        n = self.u32()
        s = bytes(self.buf[self.pos:self.pos + n - 1]).decode(errors="replace") if n else ""
        self.pos += n
        return s

    def byte(self) -> int:
        v = self.buf[self.pos]
        self.pos += 1
        return v

    def header(self) -> SimpleNamespace:
        sec, nanosec = self.fmt(_TIME, 4)
        return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id=self.string())

    def doubles(self, n: int) -> tuple[float, ...]:
        self.align(8)
        v = struct.unpack_from(f"<{n}d", self.buf, self.pos)
        self.pos += 8 * n
        return v


def diagnostic_array(buf: bytes, start: int) -> SimpleNamespace:
    r = _Reader(buf, start)
    header = r.header()
    status = []
    for _ in range(r.u32()):
        level = r.byte()
        name, message, hardware_id = r.string(), r.string(), r.string()
        values = [SimpleNamespace(key=r.string(), value=r.string()) for _ in range(r.u32())]
        status.append(SimpleNamespace(level=level, name=name, message=message, hardware_id=hardware_id,
                                      values=values))
    return SimpleNamespace(header=header, status=status)


_U64 = struct.Struct("<Q")
_F64 = struct.Struct("<d")


def planner_reference(buf: bytes, start: int) -> SimpleNamespace:
    r = _Reader(buf, start)
    header = r.header()
    period = r.u32()
    (step,) = r.fmt(_U64, 8)
    (period_s,) = r.fmt(_F64, 8)
    z_reset = r.doubles(4)
    z_target = r.doubles(4)
    (u_m,) = r.fmt(_F64, 8)
    feasible = bool(r.byte())
    status = r.byte()
    reason = r.string()
    (cost,) = r.fmt(_F64, 8)
    (solve_time_s,) = r.fmt(_F64, 8)
    horizon = r.u32()
    plan_z = r.doubles(r.u32())
    plan_v = r.doubles(r.u32())
    return SimpleNamespace(header=header, period=period, step=step, period_s=period_s, z_reset=z_reset,
                           z_target=z_target, u_m=u_m, feasible=feasible, status=status, reason=reason, cost=cost,
                           solve_time_s=solve_time_s, horizon=horizon, plan_z=plan_z, plan_v=plan_v)


def first_status_name(raw: bytes) -> tuple[int, str]:
    """``(number of statuses, the first one's name)`` of a DiagnosticArray's CDR bytes, read no further."""
    r = _Reader(raw, 0)
    r.fmt(_TIME, 4)
    r.string()
    count = r.u32()
    if not count:
        return 0, ""
    r.byte()
    return count, r.string()


def sections(schema: str) -> dict[str, list[tuple[str, str]]]:
    """``{type: [(field type, name)]}`` of a ros2msg schema with its dependencies ('' = the type itself)."""
    out: dict[str, list[tuple[str, str]]] = {}
    name = ""
    for k, part in enumerate(schema.split("=" * 80)):
        lines = part.strip("\n").splitlines()
        if k and lines and lines[0].startswith("MSG:"):
            name = lines[0][4:].strip()
            lines = lines[1:]
        fields = []
        for line in lines:
            line = line.split("#", 1)[0].strip()
            if not line or "=" in line:
                continue
            parts = line.split()
            if len(parts) >= 2:
                fields.append((parts[0], parts[1]))
        out[name] = fields
    return out


_HEADER = [("builtin_interfaces/Time", "stamp"), ("string", "frame_id")]
_TIME_FIELDS = [("int32", "sec"), ("uint32", "nanosec")]
_KNOWN: dict[str, tuple[dict[str, list[tuple[str, str]]], Callable[[bytes, int], SimpleNamespace]]] = {
    "diagnostic_msgs/msg/DiagnosticArray": ({
        "": [("std_msgs/Header", "header"), ("DiagnosticStatus[]", "status")],
        "std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME_FIELDS,
        "diagnostic_msgs/DiagnosticStatus": [("byte", "level"), ("string", "name"), ("string", "message"),
                                             ("string", "hardware_id"), ("KeyValue[]", "values")],
        "diagnostic_msgs/KeyValue": [("string", "key"), ("string", "value")],
    }, diagnostic_array),
    "fxts_msgs/msg/PlannerReference": ({
        "": [("std_msgs/Header", "header"), ("uint32", "period"), ("uint64", "step"), ("float64", "period_s"),
             ("float64[4]", "z_reset"), ("float64[4]", "z_target"), ("float64", "u_m"), ("bool", "feasible"),
             ("uint8", "status"), ("string", "reason"), ("float64", "cost"), ("float64", "solve_time_s"),
             ("uint32", "horizon"), ("float64[]", "plan_z"), ("float64[]", "plan_v")],
        "std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME_FIELDS,
    }, planner_reference),
}


def parser_for(type_name: str, schema: str) -> Callable[[bytes, int], SimpleNamespace] | None:
    """A parser ``(buffer, start of the CDR bytes) -> message`` when ``schema`` is the one we know."""
    known = _KNOWN.get(type_name)
    if known is None:
        return None
    want, parse = known
    have = sections(schema)
    if any(have.get(name) != fields for name, fields in want.items()):
        return None
    return parse
