"""Start gate: wait, by discovery, until a node's publishers are matched to their subscribers.

A message published before a reliable subscriber has matched is still delivered to it later when
both ends are TRANSIENT_LOCAL, but only while the publisher lives: a node that dies before the
recorder has matched it would take its history along. So every node of the graph waits, before
its first message, until each of its streams has the subscribers the launcher expects.

A count alone can be met by an outsider: a foreign node subscribing early made the plant start
before the planner (a VOLATILE reader) had matched, and the planner never saw state 0. So a
stream can also name the nodes that must be among its readers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

from rclpy.node import Node
from rclpy.publisher import Publisher

from fxts_ros.node_main import StopFlag


class Readers(NamedTuple):
    """What one publisher waits for: ``count`` matched subscriptions, ``names`` among them."""

    publisher: Publisher
    count: int
    names: Sequence[str] = ()
    """Node names (``name`` in any namespace, or ``/ns/name``) that must subscribe."""


def missing_readers(node: Node, readers: Readers) -> list[str]:
    """The named readers of ``readers.publisher``'s topic that discovery has not shown yet."""
    if not readers.names:
        return []
    present: set[str] = set()
    for info in node.get_subscriptions_info_by_topic(readers.publisher.topic_name):
        present.add(info.node_name)
        present.add(f"{info.node_namespace.rstrip('/')}/{info.node_name}")
    return [name for name in readers.names if name not in present]


def wait_for_subscribers(
    wanted: Sequence[Readers | tuple[Publisher, int]], *, stop: StopFlag, timeout_s: float, node: Node | None = None
) -> str | None:
    """Block until every publisher has its matched subscriptions (and its named readers).

    ``node`` (the publishers' node) is needed only when some entry names readers. Returns None
    when all are there, ``"stopped"`` on a stop request, else a message naming the topic that is
    short after ``timeout_s`` of wall time.
    """
    entries = [w if isinstance(w, Readers) else Readers(*w) for w in wanted]
    if node is None and any(r.names for r in entries):
        msg = "wait_for_subscribers: named readers need the publishers' node"
        raise ValueError(msg)

    def short() -> tuple[Readers, list[str]] | None:
        for r in entries:
            absent = missing_readers(node, r)  # type: ignore[arg-type]
            if absent or r.publisher.get_subscription_count() < r.count:
                return r, absent
        return None

    deadline = time.monotonic() + timeout_s
    while True:
        lacking = short()
        if lacking is None:
            return None
        if stop.requested:
            return "stopped"
        if time.monotonic() > deadline:
            r, absent = lacking
            p = r.publisher
            text = f"only {p.get_subscription_count()} of {r.count} expected subscribers of {p.topic_name} "
            if absent:
                text += f"(not subscribed: {', '.join(absent)}) "
            return text + f"appeared within {timeout_s} s"
        time.sleep(0.005)


def gate_open(
    node: Node, wanted: Sequence[Readers | tuple[Publisher, int]], *, stop: StopFlag, timeout_s: float,
    report: Callable[[str], object] | None = None,
) -> bool:
    """:func:`wait_for_subscribers` for a node's ``run()``: True when the readers are there;
    on a timeout the message goes to ``report`` (default: the node's error log)."""
    failed = wait_for_subscribers(wanted, stop=stop, timeout_s=timeout_s, node=node)
    if failed is not None and failed != "stopped":
        (report or node.get_logger().error)(failed)
    return failed is None
