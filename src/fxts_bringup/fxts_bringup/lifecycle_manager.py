"""The launcher's lifecycle manager: takes a run's managed nodes to active through their services.

As nav2's lifecycle manager does, it is a plain client of the standard services
(``<node>/get_state``, ``<node>/change_state``): it waits until every node answers, then takes
them through the graph's sequence (:mod:`fxts_ros.lifecycle_sequence`, the one the container uses
for the nodes it hosts: configure all, activate wave by wave, the plant last, so that its first
state finds everyone acting on it). The nodes may live in any process of the run, or on another
host of its domain: the manager only sees services.

An answer can be lost. Fast DDS sends a service's response only once the server has discovered
the client's response reader, and waits for that at most 100 ms (less when it does not yet know
the client's request writer: then it takes the client for gone, and drops the answer without a
word); a client's ``service_is_ready`` only says that its requests will arrive. With a whole
graph discovering itself at once on a loaded machine, a node can configure and its answer never
come ("failed to send response ... client will not receive response", as nav2's lifecycle manager
meets it at start-up). The manager therefore does not wait on one answer: a question that changes nothing
(``get_state``, ``get_parameters``) is asked again every ``ASK_AGAIN_S`` until one answer comes,
and a transition that has not answered is looked at with ``get_state``: the node is in the
transition's goal state only if the transition succeeded (a failed one goes back).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from fxts_ros import lifecycle_sequence
from fxts_ros.domain import discovery_env, discovery_of
from fxts_ros.graph import GRAPH, Graph

__all__ = ["LifecycleError", "LifecycleManager"]

TRANSITION_TIMEOUT_S = 30.0
"""A transition answers in well under a second, but a realtime planner's configure starts its
solver's process (seconds on a loaded machine); this bounds a node that is stuck."""

ASK_AGAIN_S = 1.0
"""How long the manager waits for an answer before it asks again (see the module docstring)."""

_TRANSITIONS = {"configure": Transition.TRANSITION_CONFIGURE, "activate": Transition.TRANSITION_ACTIVATE,
                "deactivate": Transition.TRANSITION_DEACTIVATE, "cleanup": Transition.TRANSITION_CLEANUP}
_GOALS = {"configure": "inactive", "activate": "active", "deactivate": "inactive", "cleanup": "unconfigured"}
"""The state a node is in after each transition, and only when it succeeded."""


class LifecycleError(RuntimeError):
    """A node did not come up; the message is one line for the user."""


class LifecycleManager:
    """A node ``fxts_lifecycle_manager`` on the run's domain, driving its managed nodes."""

    def __init__(self, domain_id: int, *, namespace: str = "/", env: dict[str, str] | None = None,
                 graph: Graph = GRAPH) -> None:
        self._ctx = Context()
        self._graph = graph
        with discovery_of(env if env is not None else discovery_env(domain_id)):
            rclpy.init(context=self._ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("fxts_lifecycle_manager", namespace=namespace, context=self._ctx,
                                       start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=self._ctx)
        self._executor.add_node(self._node)
        self._get: dict[str, object] = {}
        self._change: dict[str, object] = {}

    @property
    def node(self) -> Node:
        """The manager's own rclpy node (for more clients on the run's domain)."""
        return self._node

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Serve the manager's node until ``done()`` or ``timeout_s``; whether ``done()``."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return False
            self._executor.spin_once(timeout_sec=0.01)
        return True

    def _clients(self, node: str) -> tuple[object, object]:
        if node not in self._change:
            self._get[node] = self._node.create_client(GetState, f"{node}/get_state")
            self._change[node] = self._node.create_client(ChangeState, f"{node}/change_state")
        return self._get[node], self._change[node]

    def wait_for(self, nodes: Sequence[str], *, timeout_s: float, alive: Callable[[], str | None]) -> None:
        """Until every node of ``nodes`` offers its lifecycle services; ``alive()`` names a
        reason to give up (a process that died, a stop request). Raises LifecycleError."""
        deadline = time.monotonic() + timeout_s
        waiting = list(nodes)
        while waiting:
            waiting = [n for n in waiting
                       if not all(c.service_is_ready() for c in self._clients(n))]  # type: ignore[attr-defined]
            if not waiting:
                return
            problem = alive()
            if problem is not None:
                raise LifecycleError(problem)
            if time.monotonic() > deadline:
                msg = f"{', '.join(waiting)} did not offer lifecycle services within {timeout_s:g} s"
                raise LifecycleError(msg)
            self._executor.spin_once(timeout_sec=0.02)

    def state(self, node: str) -> str:
        """The node's current state label (``unconfigured``, ``inactive``, ``active``, ...)."""
        get = self._clients(node)[0]
        answer = self._answers({node: lambda: get.call_async(GetState.Request())}, "get_state")  # type: ignore[attr-defined]
        return str(answer[node].current_state.label)

    def change(self, nodes: Sequence[str], transition: str) -> list[str]:
        """Ask every node of ``nodes`` for ``transition`` at once; the nodes that refused it."""
        request = ChangeState.Request()
        request.transition.id = _TRANSITIONS[transition]
        futures = {n: self._clients(n)[1].call_async(request) for n in nodes}  # type: ignore[attr-defined]
        return [n for n, ok in self._transitions(futures, transition).items() if not ok]

    def _transitions(self, futures: Mapping[str, Any], transition: str) -> dict[str, bool]:
        """``{name: success}`` of the transition requests ``futures``: each node's answer, or, where
        none came within ``ASK_AGAIN_S``, its state seen in the transition's goal (asked again
        every ``ASK_AGAIN_S``); LifecycleError names the nodes with neither in time."""
        goal = _GOALS[transition]
        done: dict[str, bool] = {}
        looks: dict[str, Any] = {}

        def late() -> list[str]:
            for n, f in futures.items():
                if n not in done and f.done():
                    done[n] = bool(f.result().success)
            for n, f in looks.items():
                if n not in done and f.done() and f.result().current_state.label == goal:
                    done[n] = True
            return [n for n in futures if n not in done]

        def look(names: list[str]) -> None:
            looks.update({n: self._clients(n)[0].call_async(GetState.Request()) for n in names})  # type: ignore[attr-defined]

        self._wait(late, look, transition)
        return done

    def _answers(self, asks: Mapping[str, Callable[[], Any]], what: str) -> dict[str, Any]:
        """``{name: answer}``: each ask (a call that changes nothing, returning a future) made, and
        made again every ``ASK_AGAIN_S`` until one of its answers comes, all within
        ``TRANSITION_TIMEOUT_S``; LifecycleError names those that did not answer ``what`` in time."""
        pending = {n: [ask()] for n, ask in asks.items()}
        answers: dict[str, Any] = {}

        def late() -> list[str]:
            for n, futures in pending.items():
                first = next((f for f in futures if f.done()), None) if n not in answers else None
                if first is not None:
                    answers[n] = first.result()
            return [n for n in pending if n not in answers]

        def again(names: list[str]) -> None:
            for n in names:
                pending[n].append(asks[n]())

        self._wait(late, again, what)
        return answers

    def _wait(self, late: Callable[[], list[str]], again: Callable[[list[str]], None], what: str) -> None:
        """Serve the manager's node until ``late()`` names no one, calling ``again`` with those it
        names every ``ASK_AGAIN_S``; LifecycleError names them after ``TRANSITION_TIMEOUT_S``."""
        deadline = time.monotonic() + TRANSITION_TIMEOUT_S
        again_at = time.monotonic() + ASK_AGAIN_S
        while names := late():
            now = time.monotonic()
            if now > deadline:
                msg = f"{', '.join(names)} did not answer {what} within {TRANSITION_TIMEOUT_S:g} s"
                raise LifecycleError(msg)
            if now >= again_at:
                again(names)
                again_at = now + ASK_AGAIN_S
            self._executor.spin_once(timeout_sec=0.02)

    def set_parameters(self, node: str, values: Mapping[str, Any]) -> list[str]:
        """Set ``values`` on ``node`` (unconfigured: its configure validates them); the problems,
        one line each. A whole number is sent as a float where the node declared a float."""
        names = list(values)
        got = self._call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names))
        declared = dict(zip(names, (v.type for v in got.values), strict=True))
        params = []
        for name, value in values.items():
            kind = declared[name]
            if kind == ParameterType.PARAMETER_DOUBLE and isinstance(value, int):
                value = float(value)
            elif kind == ParameterType.PARAMETER_DOUBLE_ARRAY:
                value = [float(v) for v in value]
            params.append(Parameter(name, value=value).to_parameter_msg())
        result = self._call(SetParameters, f"{node}/set_parameters", SetParameters.Request(parameters=params))
        return [f"{node}.{p.name}: {r.reason}" for p, r in zip(params, result.results, strict=True) if not r.successful]

    def _call(self, srv_type: Any, name: str, request: Any) -> Any:
        """The answer of ``name`` to ``request``: a question, or a setting asked again unchanged."""
        client = self._node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=TRANSITION_TIMEOUT_S):
                msg = f"{name} is not offered"
                raise LifecycleError(msg)
            return self._answers({name: lambda: client.call_async(request)}, name)[name]
        finally:
            self._node.destroy_client(client)

    def bring_up(self, nodes: Sequence[str]) -> list[tuple[str, str]]:
        """Configure ``nodes``, then activate them in the graph's waves (the plant last).

        Returns ``[(node, transition)]`` of the refusals (empty: every node is active).
        """
        return lifecycle_sequence.bring_up(nodes, self.change, self._graph)

    def bring_down(self, nodes: Sequence[str]) -> list[tuple[str, str]]:
        """Take each node of ``nodes`` back to unconfigured from where it is, ready for another
        run. Returns ``[(node, transition)]`` of the refusals."""
        return lifecycle_sequence.bring_down(nodes, self.state, self.change, self._graph)

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=0)
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)
