"""The two sides of the final-status stress test (``test_final_status.py``).

``listener``: an rclpy node ``final_status_listener``, spun as the plant tests' scripted controller
spins, that takes a stream and /diagnostics and prints ``final <node>`` for every final status.
It also says (on ``final_status/seen``) which nodes it has discovered as publishers of both.

``nodes ROUND N BURST``: one process hosting N nodes in a container that is the whole graph (as
``launch.py run`` hosts it: outside subscribers are tools). Each node waits until the listener
is matched with it both ways (its own readers, and the listener's word that it sees the node's
writers: discovery is not symmetric, and a reader drops what a writer it does not know yet
sends), sends BURST messages on the stream (the listener falls behind), then ends; the process
finishes its nodes and exits, as every fxts process does (:func:`fxts_ros.process.run`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Int32, String

from fxts_ros import diagnostics, qos, topics
from fxts_ros.component import Component
from fxts_ros.diagnostic_keys import FINAL
from fxts_ros.gate import Readers, StartGate
from fxts_ros.host import Host
from fxts_ros.process import run

LISTENER = "final_status_listener"
STREAM = "final_status/stream"
SEEN = "final_status/seen"
START_TIMEOUT_S = 120.0
"""Only for a listener that never comes: discovery takes seconds on a loaded machine."""


class Ender(Component):
    """Streams a burst to the listener once it reads this node, then ends (its finish: the final status)."""

    def __init__(self, name: str, burst: int, *, host: Host) -> None:
        super().__init__(name, host=host)
        self._pub = self.stream_publisher(Int32, STREAM, qos.STREAM)
        self.diag = diagnostics.Diagnostics(self, status=lambda: (diagnostics.OK, "streaming"))
        self.diag.track(self._pub)
        self._gate = StartGate(self, [Readers(self._pub, 1, (LISTENER,)), Readers(self.diag.publisher, 1, (LISTENER,))],
                               timeout_s=START_TIMEOUT_S)
        self._seen = False
        self._seen_by = math.inf
        self.stream_subscription(String, SEEN, self._on_seen, qos.DIAGNOSTICS)
        self._burst = burst

    def _on_seen(self, msg: String) -> None:
        self._seen = self._seen or msg.data == self.full_name

    def poll(self, now: float) -> float:
        if not self._gate.is_open:
            failed = self._gate.check(now)
            if failed is not None:
                self.end(1, failed)
                return math.inf
            if not self._gate.is_open:
                return self._gate.next_check
            self._seen_by = now + START_TIMEOUT_S
        if not self._seen:
            if now > self._seen_by:
                self.end(1, f"{LISTENER} never said it sees {self.full_name}")
                return math.inf
            return self._seen_by  # the listener's word, when it comes, is followed by a poll
        for k in range(self._burst):
            self._pub.publish(Int32(data=k))
        self.end(0)
        return math.inf

    def finish(self) -> None:
        self.diag.finish(self._pub)


def _ender(name: str, burst: int) -> Callable[..., Component]:
    def factory(*, host: Host) -> Component:
        return Ender(name, burst, host=host)

    return factory


def nodes(round_: int, n: int, burst: int) -> int:
    return run([_ender(f"final_{round_}_{i}", burst) for i in range(n)], [], prog="final_status_nodes",
               outside_are_tools=True)


class Listener(Node):
    def __init__(self) -> None:
        super().__init__(LISTENER)
        self.create_subscription(Int32, STREAM, lambda _m: None, qos.STREAM_SUB)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DIAGNOSTICS)
        self._seen_pub = self.create_publisher(String, SEEN, qos.DIAGNOSTICS)
        self._said: set[str] = set()

    def say_seen(self) -> None:
        """Name the nodes this one has discovered on both topics (its readers then match them)."""
        def writers(topic: str) -> set[str]:
            return {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in self.get_publishers_info_by_topic(topic)}

        for name in sorted((writers(STREAM) & writers(topics.DIAGNOSTICS)) - self._said):
            self._said.add(name)
            self._seen_pub.publish(String(data=name))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if any(kv.key == FINAL for kv in status.values):
                print(f"final {status.name}", flush=True)


def listener() -> None:
    rclpy.init()
    node = Listener()
    print("listening", flush=True)
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            node.say_seen()
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    if sys.argv[1] == "listener":
        listener()
    else:
        raise SystemExit(nodes(int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])))
