"""A node's /diagnostics: counters and a status published about once a second, and at shutdown.

The final message of each node carries its publish counts (``published:<topic>``), which the
launcher's summary compares with what the recorder wrote.
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher

from fxts_ros import qos, topics

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR

StatusFn = Callable[[], tuple[int, str]]


class Diagnostics:
    """Counters of one node, published on /diagnostics at ``period_s`` of wall time."""

    def __init__(self, node: Node, *, status: StatusFn, period_s: float = 1.0) -> None:
        self._node = node
        self._status = status
        self.counters: dict[str, int | float | str] = {}
        self.published: dict[str, int] = {}
        self.publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self._name = f"{node.get_namespace().rstrip('/')}/{node.get_name()}"
        self._final = False
        self._timer = node.create_timer(period_s, self.publish)

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to counter ``key``."""
        self.counters[key] = int(self.counters.get(key, 0)) + n

    def publish(self) -> None:
        """Publish the current status and counters (also called for the final message)."""
        level, message = self._status()
        self.published[topics.DIAGNOSTICS] = self.published.get(topics.DIAGNOSTICS, 0) + 1
        values = [KeyValue(key=k, value=str(v)) for k, v in self.counters.items()]
        values += [KeyValue(key=f"published:{t}", value=str(n)) for t, n in self.published.items()]
        if self._final:
            # Marks the node's last message: its published counts are complete (a node that was
            # killed never sends one, and the summary then knows its counts are not final).
            values.append(KeyValue(key="final", value="1"))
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

    def finish(self, *publishers: Publisher, timeout_s: float = 2.0) -> None:
        """A node's last act: the final status, then wait until every reliable subscriber (the
        recorder) has acknowledged everything sent on ``publishers`` and on /diagnostics."""
        self.stop()
        self.publish()
        timeout = Duration(seconds=timeout_s)
        for pub in (*publishers, self.publisher):
            pub.wait_for_all_acked(timeout=timeout)
