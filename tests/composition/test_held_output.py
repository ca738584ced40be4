"""HeldOutput: what a reacting node sends before its readers are there goes out later, in order."""

from __future__ import annotations

import math

from fxts_ros.held_output import LOOK_EVERY_S, HeldOutput


class Pub:
    def __init__(self) -> None:
        self.readers = 0
        self.sent: list[object] = []

    def subscriber_count(self) -> int:
        return self.readers

    def publish(self, message: object) -> None:
        self.sent.append(message)


def test_held_until_every_stream_has_its_readers_then_in_order_then_straight_through() -> None:
    a, b = Pub(), Pub()
    out = HeldOutput([a, b], [1, 2])
    assert out.holding and out.next_look(10.0) == math.inf  # nothing held yet: nothing to look for
    out.send(a.publish, "a0")
    out.send(b.publish, "b0")
    assert a.sent == b.sent == [] and out.next_look(10.0) == 10.0 + LOOK_EVERY_S
    a.readers, b.readers = 1, 1  # b still lacks one
    out.send(a.publish, "a1")
    assert a.sent == [] and out.next_look(11.0) == 11.0 + LOOK_EVERY_S
    b.readers = 2
    assert out.next_look(12.0) == math.inf  # released by the look
    assert (a.sent, b.sent) == (["a0", "a1"], ["b0"]) and not out.holding
    a.readers = 0  # a reader that leaves later does not hold the stream again
    out.send(a.publish, "a2")
    assert a.sent == ["a0", "a1", "a2"]


def test_nothing_is_held_when_no_readers_are_named() -> None:
    a = Pub()
    out = HeldOutput([a], [])  # no count given: none waited for
    out.send(a.publish, "x")
    assert a.sent == ["x"] and not out.holding and out.next_look(0.0) == math.inf
