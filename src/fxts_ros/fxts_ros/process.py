"""The ``main()`` of every fxts process: host the nodes, drive them until done or stopped, finish cleanly.

A configuration error (``ValueError`` while creating a node, or an ``autostart`` node refusing to
configure) prints one line naming the parameter and exits 2, before anything runs. Managed nodes
without ``autostart`` wait, unconfigured, for a lifecycle manager (:mod:`fxts_ros.managed`). The
process that hosts the plant is driven by the step loop, any other by the event loop.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from fxts_ros.component import Component
from fxts_ros.container import Container
from fxts_ros.event_loop import EventLoop
from fxts_ros.graph import GRAPH, Graph
from fxts_ros.step_loop import StepLoop
from fxts_ros.stop import StopSignals

__all__ = ["loop_for", "run"]


def loop_for(container: Container) -> EventLoop | StepLoop:
    """The loop that drives ``container``: the step loop when it hosts the plant."""
    comps = container.components
    plant = next((c for c in comps if c.loop_part == "plant"), None)
    if plant is None:
        return EventLoop(container)
    return StepLoop(container, plant, [c for c in comps if c.loop_part in ("boundary", "update")])


def run(factories: Sequence[Callable[..., Component]], args: Sequence[str] | None = None, *,
        prog: str | None = None, outside_are_tools: bool = False, graph: Graph = GRAPH) -> int:
    """Host ``factories`` (in the graph's order), drive them, finish; the process's exit code.

    ``outside_are_tools``: the nodes are the whole graph (see :class:`Container`). Every node can
    publish its final diagnostics and wait for its readers' acknowledgements after a stop request,
    because SIGINT/SIGTERM only ask the loop to stop (:mod:`fxts_ros.stop`).
    """
    prog = prog or sys.argv[0].rsplit("/", 1)[-1]
    with StopSignals() as stop:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        container = Container(outside_are_tools=outside_are_tools, graph=graph)
        try:
            try:
                for factory in factories:
                    container.add(factory)
                container.wire()
                refused = container.bring_up(autostart_only=True)
                if refused is not None:
                    raise ValueError(refused)
            except ValueError as exc:
                print(f"{prog}: configuration error: {exc}", file=sys.stderr)
                container.destroy()
                return 2
            try:
                loop_for(container).run(stop)
            except (KeyboardInterrupt, ExternalShutdownException):
                pass
            finally:
                container.finish()
            code = container.exit_code()
            failure = container.failure or next(
                (f"{c.full_name}: {c.failure}" for c in container.components if c.exit_code and c.failure), None)
            if failure is not None:
                print(f"{prog}: {failure}", file=sys.stderr, flush=True)
            container.destroy()
            return code
        finally:
            rclpy.try_shutdown()
