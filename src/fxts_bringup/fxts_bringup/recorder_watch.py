"""The launcher's view of the recorder: a node on the run's domain subscribed to its status.

The recorder publishes ``fxts_msgs/RecorderStatus`` on ``fxts/recorder_status`` under the run's
namespace (:mod:`fxts_bag.run_status`: reliable, TRANSIENT_LOCAL, depth 1). :class:`RecorderWatch`
keeps the newest one as a :class:`RecorderState`; it has no thread of its own: the launcher's
loops call :meth:`RecorderWatch.latest` (or :meth:`RecorderWatch.wait_for`), which takes what DDS
delivered meanwhile. The DDS reader keeps the newest sample until it is taken, also after the
recorder's process has exited (it waits for the acknowledgement of its last status), so the
launcher reads DONE after the process is gone.

Like the lifecycle manager, it has an rclpy context of its own, initialised on the run's domain
with the run's discovery settings.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RecorderState", "RecorderWatch"]

@dataclass(frozen=True)
class RecorderState:
    """One status of the recorder (``fxts_msgs/RecorderStatus``, read once)."""

    state: str
    """``ready``, ``recording``, ``draining`` or ``done``."""
    elapsed_s: float
    """The recorder's monotonic seconds since it started, when it made this status."""
    wall_time_s: float
    """The recorder's wall clock (seconds since the epoch) when it made this status."""
    clock_ns: int | None
    """The newest simulated time recorded on /clock; None before the first."""
    messages: int
    counts: dict[str, int] = field(default_factory=dict)
    final: tuple[str, ...] = ()
    """Nodes whose final /diagnostics the bag holds."""
    complete: tuple[str, ...] = ()
    other_namespaces: int = 0
    live_view: str | None = None
    bag: str = ""


def _state_of(msg: Any) -> RecorderState:
    from fxts_bag.run_status import STATES  # noqa: PLC0415

    return RecorderState(
        state=STATES.get(msg.state, f"unknown ({msg.state})"), elapsed_s=msg.elapsed_s,
        wall_time_s=msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
        clock_ns=None if msg.clock_ns < 0 else msg.clock_ns, messages=msg.messages,
        counts=dict(zip(msg.topics, (int(c) for c in msg.counts), strict=True)),
        final=tuple(msg.final_nodes), complete=tuple(msg.complete_nodes), other_namespaces=msg.other_namespaces,
        live_view=msg.live_view or None, bag=msg.bag)


class RecorderWatch:
    """Follows the status of the recorder of the run in ``namespace`` once :meth:`connect` put it
    on the run's domain (before that, and after :meth:`close`, :meth:`latest` takes nothing)."""

    def __init__(self, *, namespace: str = "/", name: str = "fxts_launcher") -> None:
        self.namespace = namespace
        self._name = name
        self._latest: RecorderState | None = None
        self._received = 0
        self._node: Any = None
        self._closed = False

    def connect(self, domain_id: int, *, env: dict[str, str] | None = None) -> RecorderWatch:
        """Join ``domain_id`` and subscribe. ``env``: the run's ROS environment (discovery range,
        peers); by default localhost-only discovery on that domain."""
        import rclpy  # noqa: PLC0415
        from fxts_msgs.msg import RecorderStatus  # noqa: PLC0415
        from rclpy.context import Context  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

        from fxts_bag.run_status import QOS, TOPIC  # noqa: PLC0415
        from fxts_ros.domain import discovery_env, discovery_of  # noqa: PLC0415

        if self._node is not None:
            return self
        self._rclpy = rclpy
        self._ctx = Context()
        with discovery_of(env if env is not None else discovery_env(domain_id)):
            rclpy.init(context=self._ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node(self._name, namespace=self.namespace, context=self._ctx,
                                       start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=self._ctx)
        self._executor.add_node(self._node)
        self._sub = self._node.create_subscription(RecorderStatus, TOPIC, self._on_status, QOS)
        return self

    def _on_status(self, msg: Any) -> None:
        self._latest = _state_of(msg)
        self._received += 1

    @property
    def topic(self) -> str:
        return self._sub.topic_name

    def latest(self) -> RecorderState | None:
        """The newest status the recorder published (None before the first), after taking what
        has arrived meanwhile."""
        if self._node is None or self._closed:
            return self._latest
        while True:  # one status per spin; the reader keeps only the newest anyway
            before = self._received
            self._executor.spin_once(timeout_sec=0.0)
            if self._received == before:
                return self._latest

    def wait_for(self, done: Callable[[RecorderState], bool], timeout_s: float,
                 alive: Callable[[], str | None] = lambda: None) -> RecorderState | None:
        """Until a status satisfies ``done`` (and returns it); None after ``timeout_s``, or at
        once when ``alive()`` names a reason to give up (a process that died)."""
        deadline = time.monotonic() + timeout_s
        while True:
            st = self.latest()
            if st is not None and done(st):
                return st
            if alive() is not None or time.monotonic() > deadline or self._node is None:
                return None
            self._executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        """Leave the domain (once; the newest status stays readable)."""
        if self._closed:
            return
        self.latest()
        self._closed = True
        if self._node is None:
            return
        self._executor.shutdown(timeout_sec=0)
        self._node.destroy_node()
        self._rclpy.try_shutdown(context=self._ctx)
