"""A composable node: it never owns the process's loop; the host that creates it drives it.

As with rclcpp_components, the same class runs alone (its entry point hosts it in a container of
one) or composed with others in one process. A component

* knows its host only through :class:`fxts_ros.host.Host`;
* creates its streams with :meth:`Component.stream_publisher` and
  :meth:`Component.stream_subscription` (the host routes them in-process or through DDS, see
  :mod:`fxts_ros.intra`); timers and parameter services are plain rclpy and are served by the
  host's executor;
* does its work in :meth:`Component.poll`, which must return promptly and says when it wants to
  be polled again; the host polls it after every delivery, and the step loop in the graph's order
  (:mod:`fxts_ros.step_loop`), so a subscription's callback only needs to store what it gets;
* ends itself with :meth:`Component.end` (the plant after its duration, or a fatal error), and
  publishes its last words in :meth:`Component.finish`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, MutableSequence
from typing import TYPE_CHECKING, Any, TypeVar

from rclpy.node import Node
from rclpy.qos import QoSProfile

if TYPE_CHECKING:
    from fxts_ros.gate import StartGate
    from fxts_ros.host import Host
    from fxts_ros.intra import Outlet

M = TypeVar("M")

EARLY_MAX = 10_000
"""Messages a node holds until its start gate opens (the newest are kept: one second at 10 kHz)."""

__all__ = ["Component"]


class Component(Node):
    """Base class of the fxts nodes."""

    ends_run: bool = False
    """True for the node whose end is the end of the run (the plant): the host then stops."""

    serves_executor: bool = True
    """False for a node with no timers or services (the recorder): nothing to serve."""

    loop_part: str = "none"
    """Its part in the step loop (:mod:`fxts_ros.step_loop`): ``plant``, ``boundary`` or ``update``
    for a node the loop calls in the graph's order; ``none`` (a node of your own, the recorder):
    driven by what it receives and by its own :meth:`poll` times."""

    def __init__(self, name: str, *, host: Host, **kwargs: Any) -> None:
        super().__init__(name, context=host.context, **kwargs)
        self.host = host
        self.done = False
        self.exit_code = 0
        self.failure = ""
        """Why the node ended with a non-zero code (one line for the user)."""
        self.woken = False
        """Set by the host when one of :meth:`wait_handles` has data; the node clears it."""

    @property
    def full_name(self) -> str:
        """``/namespace/name``, as the node appears in the ROS graph and in /diagnostics."""
        return f"{self.get_namespace().rstrip('/')}/{self.get_name()}"

    def stream_publisher(self, msg_type: Any, topic: str, qos: QoSProfile, *, keep_history: bool = False) -> Outlet:
        """A publisher of ``topic`` that delivers in-process where it can.

        ``keep_history``: also publish to DDS while nobody outside listens, so that a late
        TRANSIENT_LOCAL subscriber finds the history (for low-rate topics; see fxts_ros.intra).
        """
        return self.host.outlet(self, msg_type, topic, qos, keep_history=keep_history)

    def stream_subscription(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: QoSProfile, *,
        samples: bool = False, wanted_cdr: Callable[[bytes], bool] | None = None,
    ) -> None:
        """Receive ``topic`` in ``callback``, in-process or through DDS.

        ``samples``: a type with a layout (:mod:`fxts_ros.cdr`: the 10 kHz streams) arrives as its
        plain values (:mod:`fxts_ros.samples`), handed over inside the publisher's ``publish`` when
        it is in the process: the callback must then only store it (and check it), never publish.
        Otherwise message objects arrive, delivered after the publishing callback returns.
        ``wanted_cdr``: through DDS, take the serialised message first and deliver only those it
        accepts (a subscriber that needs few of many messages).
        """
        self.host.subscribe(self, msg_type, topic, callback, qos, samples=samples, wanted_cdr=wanted_cdr)

    def on_wired(self) -> None:
        """Called once every node of the container exists and its streams are routed."""

    def poll(self, now: float) -> float:
        """Do due work at ``now`` (``time.monotonic()``); return when to be polled again.

        Every message delivery is also followed by a poll, so a node whose work is driven by
        messages returns ``math.inf``.
        """
        del now
        return math.inf

    def wait_handles(self) -> list[Any]:
        """Subscriptions the node takes from itself in :meth:`poll` (the host only waits on them,
        and sets :attr:`woken` when one has data)."""
        return []

    def through_gate(
        self, gate: StartGate, now: float, held: MutableSequence[M], handle: Callable[[M], None]
    ) -> float | None:
        """None once ``gate`` is open; until then when to poll again.

        Messages that came before it opened wait in ``held`` and go to ``handle`` when it opens;
        a gate that times out ends the node with its message.
        """
        if gate.is_open:
            return None
        failed = gate.check(now)
        if failed is not None:
            self.end(1, failed)
            return math.inf
        if not gate.is_open:
            return gate.next_check
        early = list(held)
        held.clear()
        for msg in early:
            handle(msg)
        return None

    def end(self, code: int = 0, failure: str = "") -> None:
        """Mark the node as done; a non-zero ``code`` with ``failure`` ends the run as failed."""
        self.done = True
        self.exit_code = code
        if failure:
            self.failure = failure
            self.get_logger().error(failure)

    def finish(self) -> None:
        """The node's last act before it is destroyed (final diagnostics, flushing files)."""
