"""``fxts_container``: one process hosting any set of the graph's nodes (a component container).

    fxts_container [--whole-graph] ROLE[=MODULE:CLASS] [ROLE ...] [--ros-args ...]

ROLE is a node of the graph (``fxts_ros.graph.GRAPH``: fxts_recorder, segway_sim, fxts_planner,
fxts_controller); ``=MODULE:CLASS`` hosts a :class:`fxts_ros.component.Component` subclass of
your own in that role instead (a controller to swap in, say), or a node the graph does not have
(a monitor of your own). The graph's nodes are created in the graph's order whatever the order
given (the recorder first: its subscriptions exist before anything is published), others at the
places they are given among them (the launcher names an extended graph's nodes in its order), and
all are finished in reverse. ``--whole-graph``: these nodes are the
whole graph (the default when every node of the graph is named), so every subscriber outside the
process is a tool. ``--ros-args`` apply to every node of the process: ``-p NODE:PARAM:=VALUE`` or a
parameter file's ``NODE:`` section targets one node, ``-p PARAM:=VALUE`` every node that declares
PARAM.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from rclpy.utilities import remove_ros_args

from fxts_ros import process
from fxts_ros.component import Component
from fxts_ros.graph import GRAPH, Graph

__all__ = ["SpecError", "load", "main"]


class SpecError(ValueError):
    """A component named on the command line cannot be hosted; the message says why."""


def load(spec: str, graph: Graph = GRAPH) -> tuple[str, type[Component]]:
    """``(role, class)`` of ``ROLE`` (a node of ``graph``) or ``NAME=MODULE:CLASS``."""
    role, _, target = spec.partition("=")
    if role not in graph and not target:
        msg = f"unknown node {role!r}: choose from {', '.join(graph.names)}, or give NAME=MODULE:CLASS"
        raise SpecError(msg)
    target = target or graph[role].component
    module_name, _, class_name = target.partition(":")
    if not module_name or not class_name:
        msg = f"{spec!r}: give the class as MODULE:CLASS"
        raise SpecError(msg)
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as exc:
        msg = f"{spec!r}: cannot load {target}: {exc}"
        raise SpecError(msg) from exc
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        msg = f"{spec!r}: {target} is not a fxts_ros.component.Component"
        raise SpecError(msg)
    return role, cls


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    ours = remove_ros_args(argv)[1:]
    whole = "--whole-graph" in ours
    ours = [a for a in ours if a != "--whole-graph"]
    if not ours or any(a in ("-h", "--help") for a in ours):
        print(__doc__.strip())
        return 0 if ours else 2
    try:
        chosen = dict(load(spec) for spec in ours)
    except SpecError as exc:
        print(f"fxts_container: {exc}", file=sys.stderr)
        return 2
    if len(chosen) != len(ours):
        print("fxts_container: a role was named twice", file=sys.stderr)
        return 2
    # The paper's roles in the graph's order; a role of an extended graph (the sensor, the estimator)
    # keeps its place on the command line, which the launcher writes in its graph's order: the step
    # loop calls the nodes in this order.
    known = iter([r for r in GRAPH.names if r in chosen])
    order = [next(known) if r in GRAPH else r for r in chosen]
    recorder = GRAPH.recorder.name  # type: ignore[union-attr]
    if recorder in chosen:  # first whatever the order given: its subscriptions exist before anything is published
        order = [recorder, *(r for r in order if r != recorder)]
    whole = whole or all(r in chosen for r in GRAPH.names)
    # Hosting the whole graph, the process is every reader that matters: outside subscribers are tools.
    return process.run([chosen[r] for r in order], argv, prog="fxts_container", outside_are_tools=whole)


if __name__ == "__main__":
    sys.exit(main())
