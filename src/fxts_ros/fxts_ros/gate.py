"""Start gate: wait, by discovery, until a node's publishers are matched to their subscribers.

A message published before a reliable subscriber has matched is still delivered to it later when
both ends are TRANSIENT_LOCAL, but only while the publisher lives: a node that dies before the
recorder has matched it would take its history along. So every node of the graph waits, before
its first message, until each of its streams has the subscribers the launcher expects.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rclpy.publisher import Publisher

from fxts_ros.node_main import StopFlag


def wait_for_subscribers(
    wanted: Sequence[tuple[Publisher, int]], *, stop: StopFlag, timeout_s: float
) -> str | None:
    """Block until every ``(publisher, n)`` has ``n`` matched subscriptions.

    Returns None when they have, ``"stopped"`` on a stop request, else a message naming the topic
    that is short of subscribers after ``timeout_s`` of wall time.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        short = [(p, n) for p, n in wanted if p.get_subscription_count() < n]
        if not short:
            return None
        if stop.requested:
            return "stopped"
        if time.monotonic() > deadline:
            p, n = short[0]
            return (f"only {p.get_subscription_count()} of {n} expected subscribers of {p.topic_name} "
                    f"appeared within {timeout_s} s")
        time.sleep(0.005)
