"""``fxts_container``: one process hosting any subset of the fxts nodes (a component container).

    fxts_container ROLE[=MODULE:CLASS] [ROLE ...] [--ros-args ...]

ROLE is ``fxts_recorder``, ``segway_sim``, ``fxts_planner`` or ``fxts_controller``; ``=MODULE:CLASS``
hosts a :class:`fxts_ros.component.Component` subclass of your own in that role instead (a
controller to swap in, say). Whatever the order given, the nodes are created recorder first, then
plant, planner and controller, and finished in reverse: the recorder finalises the bag last.
``--ros-args`` apply to every node of the process: ``-p NODE:PARAM:=VALUE`` or a parameter file's
``NODE:`` section targets one node, ``-p PARAM:=VALUE`` every node that declares PARAM.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from rclpy.utilities import remove_ros_args

from fxts_ros import container
from fxts_ros.component import Component

__all__ = ["COMPONENTS", "ROLES", "load", "main"]

COMPONENTS = {
    "fxts_recorder": "fxts_bag.recorder_node:Recorder",
    "segway_sim": "segway_sim.node:SegwaySimNode",
    "fxts_planner": "fxts_planner.node:PlannerNode",
    "fxts_controller": "fxts_controller.node:ControllerNode",
}
ROLES = tuple(COMPONENTS)
"""Creation order (the recorder's subscriptions exist before anything is published)."""


class SpecError(ValueError):
    """A component named on the command line cannot be hosted; the message says why."""


def load(spec: str) -> tuple[str, type[Component]]:
    """``(role, class)`` of ``ROLE`` or ``ROLE=MODULE:CLASS``."""
    role, _, target = spec.partition("=")
    if role not in COMPONENTS:
        msg = f"unknown node {role!r}: choose from {', '.join(ROLES)}"
        raise SpecError(msg)
    target = target or COMPONENTS[role]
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
    factories = [chosen[role] for role in ROLES if role in chosen]
    # Hosting every role, the process is the whole graph: outside subscribers are tools.
    return container.run(factories, argv, prog="fxts_container", outside_are_tools=len(chosen) == len(ROLES))


if __name__ == "__main__":
    sys.exit(main())
