"""The hosted nodes' timers and services (parameters, lifecycle), answered by the host's loop.

rclpy's executors rebuild a wait set from every entity of every node and wrap each callback in a
task on each ``spin_once``: a millisecond or more, which a 10 kHz loop cannot spend every tenth of
a second without missing steps. The host's loop asks this dispatcher instead: one wait set over the
nodes' timers and services only (their streams are the loops' own business), reused while the
entities stay the same, polled without waiting, and each ready callback run at once. What rclpy's
executor does with one ready timer or request (``Executor._take_timer``/``_take_service``), done
the same way with the same calls.
"""

from __future__ import annotations

from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from fxts_ros.intra import ComponentError

__all__ = ["ServiceDispatcher"]


class ServiceDispatcher:
    """Answers the timers and service requests of ``nodes`` that are ready."""

    def __init__(self, context: Any) -> None:
        self._context = context
        self._nodes: list[Node] = []
        self._key: tuple[int, ...] = ()
        self._waitset: Any = None
        self._timers: list[tuple[Any, Node]] = []
        self._services: list[tuple[Any, Node]] = []

    def add(self, node: Node) -> None:
        self._nodes.append(node)

    def _entities(self) -> None:
        timers = [(t, n) for n in self._nodes for t in n.timers]
        services = [(s, n) for n in self._nodes for s in n.services]
        key = (*(id(t) for t, _ in timers), -1, *(id(s) for s, _ in services))
        if key != self._key:
            self._key = key
            self._timers, self._services = timers, services
            self._waitset = _rclpy.WaitSet(0, 0, len(timers), 0, len(services), 0, self._context.handle)

    def serve(self) -> int:
        """Run every ready timer and answer every waiting request; return how many."""
        self._entities()
        ws = self._waitset
        if ws is None or not self._key or self._key == (-1,):
            return 0
        ws.clear_entities()
        for t, _ in self._timers:
            ws.add_timer(t.handle)
        for s, _ in self._services:
            ws.add_service(s.handle)
        ws.wait(0)
        done = 0
        ready_timers = ws.get_ready_entities("timer")
        if ready_timers:
            for timer, node in self._timers:
                if timer.handle.pointer in ready_timers:
                    done += _run_timer(timer, node)
        ready_services = ws.get_ready_entities("service")
        if ready_services:
            for service, node in self._services:
                if service.handle.pointer in ready_services:
                    done += _answer(service, node)
        return done

    def close(self) -> None:
        self._waitset = None
        self._key = ()
        self._timers, self._services = [], []


def _name(node: Node) -> str:
    return f"{node.get_namespace().rstrip('/')}/{node.get_name()}"


def _run_timer(timer: Any, node: Node) -> int:
    try:
        with timer.handle:
            if not timer.handle.is_timer_ready():
                return 0
            timer.handle.call_timer()
    except InvalidHandle:  # destroyed meanwhile
        return 0
    try:
        timer.callback()
    except Exception as exc:
        raise ComponentError(_name(node), exc) from exc
    return 1


def _answer(service: Any, node: Node) -> int:
    n = 0
    while True:
        try:
            with service.handle:
                taken = service.handle.service_take_request(service.srv_type.Request)
        except InvalidHandle:
            return n
        if taken is None:
            return n
        request, header = taken
        if header is None:
            return n
        try:
            response = service.callback(request, service.srv_type.Response())
        except Exception as exc:
            raise ComponentError(_name(node), exc) from exc
        service.send_response(response, header)
        n += 1

