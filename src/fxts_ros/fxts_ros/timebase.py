"""Simulation time as integer nanoseconds, converted to and from ``builtin_interfaces/Time``.

The plant stamps state k with ``t_ns = k * dt_ns``; a step lies on a period boundary exactly when
``t_ns % period_ns == 0`` (:func:`fxts_ros.protocol.boundary`). Integer arithmetic keeps this exact
at 10 kHz over any run length.
"""

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def seconds_to_ns(seconds: float) -> int:
    """Round a duration in seconds to integer nanoseconds."""
    return round(seconds * NS_PER_S)


def stamp_from_ns(t_ns: int) -> Time:
    """``builtin_interfaces/Time`` of ``t_ns`` nanoseconds."""
    return Time(sec=t_ns // NS_PER_S, nanosec=t_ns % NS_PER_S)


def ns_from_stamp(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * NS_PER_S + stamp.nanosec
