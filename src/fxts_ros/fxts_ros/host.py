"""What a node sees of the process that hosts it: a small Protocol, never the host's class.

A component (:mod:`fxts_ros.component`) creates its streams through its host, which routes them
in-process or through DDS (:mod:`fxts_ros.intra`); the host's loop drives the node
(:mod:`fxts_ros.event_loop`, :mod:`fxts_ros.step_loop`). :class:`fxts_ros.container.Container` is
the host of every fxts process; a test may host nodes in one of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

    from fxts_ros.intra import Bus, Outlet

__all__ = ["Host"]


class Host(Protocol):
    """The services a hosted node uses."""

    context: Any
    """The rclpy context the node is created in."""
    bus: Bus
    """The process's in-process bus (the recorder taps it; a node may look up its outlets)."""

    def outlet(self, node: Any, msg_type: Any, topic: str, qos: QoSProfile, *, keep_history: bool = False) -> Outlet:
        """A publisher of ``topic`` for ``node`` that delivers in-process where it can."""
        ...

    def subscribe(self, node: Any, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: QoSProfile, *,
                  samples: bool = False, wanted_cdr: Callable[[bytes], bool] | None = None) -> None:
        """Deliver ``topic`` to ``callback`` once the host is wired (``samples``: as plain values
        where the type has a layout, handed over directly in-process)."""
        ...

    def local_dds_subscription(self, topic: str, n: int = 1) -> None:
        """``node`` subscribed ``topic`` through DDS although it is published in-process (``n = -1``:
        it destroyed such a subscription): those must not count as outside readers."""
        ...
