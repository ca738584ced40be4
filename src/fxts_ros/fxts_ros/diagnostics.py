"""A node's /diagnostics: counters and a status published about once a second, and at shutdown.

The final message of each node carries its publish counts (``published:<topic>``), which the
launcher's summary compares with what the recorder wrote.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence

from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fxts_ros import qos, topics
from fxts_ros.diagnostic_keys import COMPLETE, FINAL, published_key

if TYPE_CHECKING:
    from fxts_ros.component import Component
    from fxts_ros.intra import Outlet

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR

StatusFn = Callable[[], tuple[int, str]]

ACK_TIMEOUT_S = 10.0
"""How long a stopping node waits for its subscribers' acknowledgements (the launcher escalates
from SIGINT only after 15 s)."""


class Diagnostics:
    """Counters of one node, published on /diagnostics at ``period_s`` of wall time."""

    def __init__(self, node: Component, *, status: StatusFn, period_s: float = 1.0) -> None:
        self._node = node
        self._status = status
        self.counters: dict[str, int | float | str] = {}
        self.publisher = node.stream_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS, keep_history=True)
        self._tracked: list[Outlet] = []
        self._name = node.full_name
        self._final = False
        self._timer = node.create_timer(period_s, self.publish)

    def track(self, *outlets: Outlet) -> None:
        """Report how many messages each of ``outlets`` published (``published:<topic>``)."""
        self._tracked.extend(outlets)

    @property
    def published(self) -> dict[str, int]:
        """``{topic: messages published}`` of the tracked outlets and of /diagnostics, by their
        resolved names (the last diagnostics message counted: it is the one that says so)."""
        out = {o.topic: o.count for o in self._tracked}
        out[self.publisher.topic] = self.publisher.count
        return out

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to counter ``key``."""
        self.counters[key] = int(self.counters.get(key, 0)) + n

    def publish(self, *, complete: bool = False) -> None:
        """Publish the current status and counters (also called for the final message).

        ``complete``: mark the counts complete although the node goes on (it was deactivated:
        it publishes nothing more until activated again).
        """
        level, message = self._status()
        values = [KeyValue(key=k, value=str(v)) for k, v in self.counters.items()]
        published = self.published
        published[self.publisher.topic] += 1  # this message
        values += [KeyValue(key=published_key(t), value=str(n)) for t, n in published.items()]
        lifecycle = getattr(self._node, "lifecycle_state", None)
        if lifecycle is not None:
            values.append(KeyValue(key="lifecycle_state", value=lifecycle))
        if self._final:
            # Marks the node's last message: its published counts are complete (a node that was
            # killed never sends one, and the summary then knows its counts are not final).
            values.append(KeyValue(key=FINAL, value="1"))
        elif complete:
            values.append(KeyValue(key=COMPLETE, value="1"))
        status = DiagnosticStatus(
            level=level, name=self._name, message=message, hardware_id="fxts", values=values
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self._node.get_clock().now().to_msg()
        self.publisher.publish(arr)

    def stop(self) -> None:
        """Stop the periodic timer (before the final publish, which is then marked ``final``)."""
        self._timer.cancel()
        self._final = True

    def finish(self, *publishers: Outlet, timeout_s: float = ACK_TIMEOUT_S, report_loss: bool = True) -> None:
        """A node's last act: the final status, then wait until every reliable subscriber outside
        the process (the recorder, when it runs in a process of its own) has acknowledged
        everything sent on ``publishers`` (by default the tracked outlets) and on /diagnostics
        (in-process readers have it all).

        What a subscriber has not acknowledged when the process exits is lost, so the wait is
        long enough for a recorder that lags by seconds (two runs on two cores); it is said out
        loud when it runs out (unless ``report_loss`` is False: after a failure, whose own error
        line should stay the node's last word).
        """
        self.stop()
        self.publish()
        deadline = time.monotonic() + timeout_s
        for pub in (*(publishers or self._tracked), self.publisher):
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(left) and report_loss:
                self._node.get_logger().error(
                    f"a subscriber of {pub.topic} did not acknowledge everything within {timeout_s:g} s: "
                    "messages not yet delivered to it are lost"
                )


def deliver_to_tools(outlets: Sequence[Outlet], *, timeout_s: float = ACK_TIMEOUT_S) -> bool:
    """In a process that hosts the whole graph, once every node has finished: wait until the
    outside subscribers of ``outlets`` (the nodes' /diagnostics) have acknowledged everything,
    the final statuses included; False, said on stderr, if one did not within ``timeout_s``.

    The nodes themselves do not wait for such subscribers (tools: a monitor, an echo, a second
    recorder), which may lose their copies of the streams; but a final status handed to the
    forwarder and never acknowledged is lost when the process exits, and it is the one message
    every listener needs. A tool that lags behind a burst of the streams acknowledges it within
    seconds; one that left is not waited for; one wait for all the nodes together keeps the cost
    of a tool that was killed without a word to one ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    acked = True
    for outlet in outlets:
        if not outlet.wait_for_all_acked(max(0.0, deadline - time.monotonic()), tools=True):
            acked = False
    if not acked:
        print(f"fxts container: an outside subscriber of /diagnostics did not acknowledge the final statuses "
              f"within {timeout_s:g} s (killed?): it may lack them", file=sys.stderr, flush=True)
    return acked
