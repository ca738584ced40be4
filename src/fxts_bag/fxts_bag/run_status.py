"""The run's status as the recorder knows it, published on ``fxts/recorder_status``.

The launcher (:mod:`fxts_bringup.recorder_watch`) and the tests follow a run through it: they
start the graph once the recorder is READY, show the simulated time and the messages recorded,
release the nodes on other hosts once the plant's final diagnostics are in the bag, and read the
counts once it is DONE. One message type of our own (``fxts_msgs/RecorderStatus``) on a topic of
the run's namespace, reliable and TRANSIENT_LOCAL with a depth of 1, so that whoever subscribes,
early or late, gets the newest status and nothing older. It is not recorded: it says how the
recording goes, and its counts would have to count themselves.

Publishing costs tens of microseconds (rclpy serialises the message), so while the recorder
records it publishes at most every ``PERIOD_S``, and at once on every change of state.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from fxts_msgs.msg import RecorderStatus
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["DONE", "DRAINING", "PERIOD_S", "QOS", "READY", "RECORDING", "STATES", "TOPIC", "RunStatus"]

TOPIC = "fxts/recorder_status"
"""Relative: under the run's namespace, as the run's other topics."""
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
PERIOD_S = 0.1
"""While recording, a status at most this often (the launcher's progress line reads it)."""
DELIVERY_TIMEOUT_S = 2.0
"""The last status waits this long for its subscribers' acknowledgements before the recorder exits."""

READY, RECORDING, DRAINING, DONE = (RecorderStatus.STATE_READY, RecorderStatus.STATE_RECORDING,
                                    RecorderStatus.STATE_DRAINING, RecorderStatus.STATE_DONE)
STATES = {READY: "ready", RECORDING: "recording", DRAINING: "draining", DONE: "done"}
"""The values of ``RecorderStatus.state`` and their names (as the launcher says them)."""


class RunStatus:
    """The recorder's publisher of its status (``node``: the recorder)."""

    def __init__(self, node: Any, *, bag: str) -> None:
        self._cls = RecorderStatus
        self._pub = node.create_publisher(RecorderStatus, TOPIC, QOS)
        self.topic: str = self._pub.topic_name
        self._bag = bag
        self._t0 = time.monotonic()
        self._next = 0.0
        self.state = 0

    def due(self, now: float) -> bool:
        return now >= self._next

    @property
    def next_at(self) -> float:
        """When the next periodic status is due (``time.monotonic()``)."""
        return self._next

    def publish(self, state: int, *, clock_ns: int | None, counts: dict[str, int], final: Iterable[str],
                complete: Iterable[str], other_namespaces: int, live_view: str | None) -> None:
        """Publish the status now (and not again within ``PERIOD_S`` unless the state changes)."""
        msg = self._cls()
        t = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        msg.state = state
        now = time.monotonic()
        msg.elapsed_s = now - self._t0
        msg.clock_ns = -1 if clock_ns is None else clock_ns
        names = sorted(counts)
        msg.topics = names
        msg.counts = [counts[n] for n in names]
        msg.messages = sum(msg.counts)
        msg.final_nodes = sorted(final)
        msg.complete_nodes = sorted(complete)
        msg.other_namespaces = other_namespaces
        msg.live_view = live_view or ""
        msg.bag = self._bag
        self._pub.publish(msg)
        self.state = state
        self._next = now + PERIOD_S

    def delivered(self, timeout_s: float = DELIVERY_TIMEOUT_S) -> bool:
        """Wait until every subscriber acknowledged the last status (the recorder's process is
        about to exit: a TRANSIENT_LOCAL sample goes with its writer)."""
        return bool(self._pub.wait_for_all_acked(Duration(seconds=timeout_s)))
