"""Start gate: a node sends its first message only once its streams have their readers.

A message published before a reliable subscriber has matched is still delivered to it later when
both ends are TRANSIENT_LOCAL, but only while the publisher lives: a node that dies before the
recorder has matched it would take its history along. So every node of the graph waits, before
its first message, until each of its streams has the subscribers the launcher expects: readers in
the same process (the container's routes and its recorder) count at once, outside ones when DDS
discovery has matched them.

A count alone can be met by an outsider: a foreign node subscribing early made the plant start
before the planner (a VOLATILE reader) had matched, and the planner never saw state 0. So a
stream can also name the nodes that must be among its readers.

The gate never blocks: the node's ``poll`` asks it, and it looks at the graph at most every
``check_period_s``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

from rclpy.node import Node

if TYPE_CHECKING:
    from fxts_ros.intra import Outlet

__all__ = ["Readers", "StartGate"]


class Readers(NamedTuple):
    """What one stream waits for: ``count`` subscribers, ``names`` among them."""

    outlet: Outlet
    count: int
    names: Sequence[str] = ()
    """Node names (``name`` in any namespace, or ``/ns/name``) that must subscribe."""


def reader_names(node: Node, outlet: Outlet) -> set[str]:
    """Names (plain and fully qualified) of the nodes that read ``outlet``'s topic."""
    present: set[str] = set()
    for owner in outlet.local_reader_names():
        present.add(owner.rsplit("/", 1)[-1])
        present.add(owner)
    for info in node.get_subscriptions_info_by_topic(outlet.topic):
        present.add(info.node_name)
        present.add(f"{info.node_namespace.rstrip('/')}/{info.node_name}")
    return present


class StartGate:
    """Opens once every stream of ``wanted`` has its readers, or fails after ``timeout_s``."""

    def __init__(
        self, node: Node, wanted: Sequence[Readers], *, timeout_s: float, check_period_s: float = 0.005
    ) -> None:
        self._node = node
        self._wanted = [w for w in wanted if w.count > 0 or w.names]
        self._timeout_s = timeout_s
        self._check_period_s = check_period_s
        self._deadline: float | None = None
        self._next_check = 0.0
        self.is_open = not self._wanted

    def _short(self) -> tuple[Readers, list[str]] | None:
        for r in self._wanted:
            absent = [n for n in r.names if n not in reader_names(self._node, r.outlet)] if r.names else []
            if absent or r.outlet.subscriber_count() < r.count:
                return r, absent
        return None

    def check(self, now: float) -> str | None:
        """Look again (at most every ``check_period_s``); a message naming what is short once
        ``timeout_s`` has passed since the first check, else None (see :attr:`is_open`)."""
        if self.is_open or now < self._next_check:
            return None
        if self._deadline is None:
            self._deadline = now + self._timeout_s
        self._next_check = now + self._check_period_s
        lacking = self._short()
        if lacking is None:
            self.is_open = True
            return None
        if now <= self._deadline:
            return None
        r, absent = lacking
        text = f"only {r.outlet.subscriber_count()} of {r.count} expected subscribers of {r.outlet.topic} "
        if absent:
            text += f"(not subscribed: {', '.join(absent)}) "
        return text + f"appeared within {self._timeout_s} s"

    @property
    def next_check(self) -> float:
        return self._next_check
