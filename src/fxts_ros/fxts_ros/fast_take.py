"""A lean receive loop for the 10 kHz paths: one reusable rcl wait set, messages taken directly.

rclpy's executors rebuild a wait set and wrap every callback in a task on each ``spin_once``,
which costs more than the work done per message at 10 kHz. :class:`FastTake` waits on a fixed
set of subscriptions with one wait set and calls each subscription's own callback with the
taken message; everything else of the node (timers, parameter services) still runs through the
node's executor, serviced by :meth:`FastTake.spin` at most every ``service_period_s``.

Why 0.1 s and not less: in the running graph one ``SingleThreadedExecutor.spin_once(0)`` of a
node costs far more than a lockstep step (cProfile/py-spy: ~22 % of the plant's wall time at a
10 ms period); at 10 ms the whole graph ran at 350-500 steps/s, at 100 ms at 1.5-2.3k (measured
side by side, docs/performance.md). A 1 Hz diagnostics timer and parameter services answered
within 0.1 s lose nothing by it.

This uses rclpy's internal ``_rclpy.WaitSet`` and ``Subscription.handle.take_message``, the
same calls its executors make (rclpy 7.1, Jazzy).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription


class FastTake:
    """Wait on ``subs`` and dispatch their messages; service the executor now and then."""

    def __init__(
        self, node: Node, subs: Sequence[Subscription], executor: Executor, *, service_period_s: float = 0.1
    ) -> None:
        self._subs = list(subs)
        self._executor = executor
        self._service_period_s = service_period_s
        self._next_service = 0.0
        self._waitset = _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, node.context.handle)

    def _service(self) -> None:
        now = time.monotonic()
        if now >= self._next_service:
            self._next_service = now + self._service_period_s
            self._executor.spin_once(timeout_sec=0.0)

    def spin(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for messages, dispatch all that are ready; return how many."""
        self._service()
        ws = self._waitset
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout_s * 1e9))
        ready = ws.get_ready_entities("subscription")
        n = 0
        for sub in self._subs:
            handle = sub.handle
            if handle.pointer not in ready:
                continue
            while True:
                taken = handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])
                n += 1
        return n
