"""The hand-compiled CDR layouts of the 10 kHz messages against rclpy's own (de)serialiser."""

from __future__ import annotations

import math
import random

import pytest
from builtin_interfaces.msg import Time
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from fxts_ros.cdr import serializer

FRAMES = ["", "a", "base_link", "abcdefg", "abcdefgh", "ünïcode_frame", "x" * 37]


def _header(rng: random.Random) -> Header:
    return Header(stamp=Time(sec=rng.randrange(-2**31, 2**31), nanosec=rng.randrange(10**9)),
                  frame_id=rng.choice(FRAMES))


def _f(rng: random.Random) -> float:
    return rng.choice([rng.uniform(-1e3, 1e3), 0.0, -0.0, 1e-300, -1e300, math.inf, -math.inf])


def _random(msg_type, rng: random.Random):  # noqa: ANN001, ANN202
    if msg_type is SegwayState:
        return SegwayState(header=_header(rng), step=rng.randrange(2**64), p=_f(rng), v=_f(rng), theta=_f(rng),
                           omega=_f(rng), u_applied=_f(rng), lockstep=rng.random() < 0.5)
    if msg_type is VoltageCommand:
        return VoltageCommand(header=_header(rng), step=rng.randrange(2**64), u=_f(rng), u_l=_f(rng), u_m=_f(rng))
    if msg_type is ControllerStatus:
        return ControllerStatus(header=_header(rng), step=rng.randrange(2**64), period=rng.randrange(2**32),
                                mode=rng.randrange(256), h=_f(rng), dist_to_target=_f(rng), slack=_f(rng), u_l=_f(rng),
                                u_m=_f(rng), u=_f(rng), qp_status=rng.randrange(256), solve_time_s=_f(rng))
    return Clock(clock=Time(sec=rng.randrange(-2**31, 2**31), nanosec=rng.randrange(10**9)))


@pytest.mark.parametrize("msg_type", [SegwayState, VoltageCommand, ControllerStatus, Clock])
def test_layout_decodes_to_the_same_message_and_has_rclpys_length(msg_type) -> None:  # noqa: ANN001
    rng = random.Random(7)
    fast = serializer(msg_type)
    assert fast is not serialize_message
    for _ in range(2000):
        msg = _random(msg_type, rng)
        data = fast(msg)
        assert len(data) == len(serialize_message(msg))
        assert deserialize_message(data, msg_type) == msg


def test_a_NaN_survives_and_other_types_use_rclpy() -> None:
    m = VoltageCommand(u=math.nan, step=3)
    back = deserialize_message(serializer(VoltageCommand)(m), VoltageCommand)
    assert math.isnan(back.u) and back.step == 3
    assert serializer(PlannerReference) is serialize_message
