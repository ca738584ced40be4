"""The loop of a process whose nodes are driven by what arrives: messages, timers and their own clocks.

rclpy's stock executors rebuild a wait set and wrap every callback in a task on each spin, which
costs more than a 10 kHz step, so the container's nodes are driven by this loop instead, with the
executor left the slow work only. One pass (:meth:`EventLoop.iterate`):

1. deliver everything queued on the in-process bus (:mod:`fxts_ros.intra`), callbacks included;
2. poll every node (:meth:`fxts_ros.component.Component.poll`), delivering what each one
   publishes before the next is polled;
3. take what DDS has for the nodes' subscriptions: at once when the loop is idle (it then blocks
   in one reused wait set until a message or the earliest time a node asked for), at most every
   ``DDS_PERIOD_S`` while in-process traffic keeps it busy;
4. every ``SERVICE_PERIOD_S`` let the host serve the executor (timers, parameter and lifecycle
   services) and look for publishers outside the process.

The process that hosts the plant runs :class:`fxts_ros.step_loop.StepLoop` instead, which drives
the graph's order itself and uses this loop's pass only while it waits for something that does not
come from the process. A node that raises ends the run (:meth:`fxts_ros.container.Container.fail`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from fxts_ros.intra import ComponentError

if TYPE_CHECKING:
    from fxts_ros.container import Container, DdsInput
    from fxts_ros.stop import StopSignals

__all__ = ["DDS_PERIOD_S", "SERVICE_PERIOD_S", "EventLoop"]

SERVICE_PERIOD_S = 0.1
"""Timers and parameter services are answered within this (docs/performance.md: serving the
executor more often cost more than the steps in between)."""
DDS_PERIOD_S = 0.001
"""While in-process traffic keeps the loop busy, outside messages are taken this often."""
SPIN_BELOW_S = 0.0002
"""Waits shorter than this are spent polling (a realtime step is due within it)."""
IDLE_WAIT_S = 0.05
"""Longest single wait when no node asked to be polled sooner (stop requests are seen then)."""


class EventLoop:
    """Drives a container's nodes by messages, timers and the times they ask to be polled at."""

    def __init__(self, host: Container) -> None:
        self.host = host
        self._waitset: Any = None
        self._waitset_key: tuple[int, ...] = ()
        self.next_service = 0.0
        self._next_dds = 0.0

    def run(self, stop: StopSignals) -> None:
        """Until a node that ends the run is done, a node fails, or ``stop``."""
        host = self.host
        try:
            while not stop.requested and not host.ended():
                self.iterate()
        except ComponentError as exc:
            host.fail(exc)
        except Exception as exc:  # noqa: BLE001 - the loop's own machinery: still finish
            host.fail(ComponentError("the container", exc))
        finally:
            self.close()

    def iterate(self, until: float = float("inf")) -> None:
        """One pass (see the module docstring); a wait for DDS ends by ``until`` (monotonic) at
        the latest. Raises :class:`ComponentError` naming a node that raised."""
        host = self.host
        bus = host.bus
        delivered = bus.dispatch()
        now = time.monotonic()
        wake = min(until, now + IDLE_WAIT_S)
        for c in host.components:
            if c.done:
                continue
            try:
                w = c.poll(now)
            except Exception as exc:
                raise ComponentError(c.full_name, exc) from exc
            if w < wake:
                wake = w
            if bus.pending:
                # What a node's work published reaches the others before they are polled.
                delivered += bus.dispatch()
        if now >= self.next_service:
            self.next_service = now + SERVICE_PERIOD_S
            host.serve()
        if delivered:
            # Something was delivered after a node was polled: poll again at once; outside
            # messages are taken every DDS_PERIOD_S meanwhile.
            self.take_due(now)
            return
        self._take(max(0.0, wake - time.monotonic()))

    def take_due(self, now: float) -> None:
        """Take what waits on DDS if ``DDS_PERIOD_S`` has passed since the last time."""
        if now >= self._next_dds:
            self._next_dds = now + DDS_PERIOD_S
            self.take_waiting()

    def take_waiting(self) -> None:
        """Take what waits on the container's DDS subscriptions, without a wait set (cheaper
        than even a zero-timeout wait while in-process traffic keeps the loop busy)."""
        for entry in self.host.dds:
            _take_all(entry)

    def _take(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for DDS messages; deliver what the container takes.

        Waits shorter than ``SPIN_BELOW_S`` are not worth a wait set (even a zero-timeout wait
        costs more than a 10 kHz step): the loop takes what is there and comes round again.
        """
        if timeout_s < SPIN_BELOW_S:
            self.take_waiting()
            return
        host = self.host
        waiting = [(c, c.wait_handles()) for c in host.components if not c.done]
        extra = [h for _c, handles in waiting for h in handles]
        subs = [entry.subscription for entry in host.dds]
        key = (*map(id, subs), *map(id, extra))
        if not key:
            if timeout_s > 0:
                time.sleep(min(timeout_s, IDLE_WAIT_S))
            return
        if key != self._waitset_key:
            self._waitset = _rclpy.WaitSet(len(key), 0, 0, 0, 0, 0, host.context.handle)
            self._waitset_key = key
        ws = self._waitset
        ws.clear_entities()
        for s in subs:
            ws.add_subscription(s.handle)
        for s in extra:
            ws.add_subscription(s.handle)
        ws.wait(int(timeout_s * 1e9))
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        for c, handles in waiting:
            if any(h.handle.pointer in ready for h in handles):
                c.woken = True
        for entry in host.dds:
            if entry.subscription.handle.pointer in ready:
                _take_all(entry)

    def close(self) -> None:
        """Drop the wait set (it holds the subscriptions' handles, which are destroyed next)."""
        self._waitset = None
        self._waitset_key = ()


def _take_all(entry: DdsInput) -> None:
    """Hand every message waiting on the entry's subscription to its handler; a failure names its owner."""
    sub = entry.subscription
    take = sub.handle.take_message
    handler = entry.handler
    try:
        while (taken := take(sub.msg_type, sub.raw)) is not None:
            handler(taken[0])
    except Exception as exc:
        raise ComponentError(entry.owner, exc) from exc
