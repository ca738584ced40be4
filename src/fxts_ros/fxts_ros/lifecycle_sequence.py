"""The order in which a run's managed nodes go through their lifecycle, for every kind of manager.

As nav2's lifecycle manager does: configure every node, then activate them wave by wave in the
graph's order (:meth:`fxts_ros.graph.Graph.activation_waves`: the readers first, the plant last,
so that its first state finds everyone acting on it); bring them down in the reverse order. The
container applies it to the nodes it hosts by calling their transitions, the launcher's lifecycle
manager through their ``change_state`` services: both hand a :data:`Change` to these functions.

Plain logic, no ROS.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from fxts_ros.graph import GRAPH, Graph

__all__ = ["Change", "bring_down", "bring_up", "waves"]

Change = Callable[[Sequence[str], str], list[str]]
"""``change(nodes, transition) -> the nodes that refused it`` (``configure``, ``activate``,
``deactivate``, ``cleanup``); the nodes of one call may transition together."""


def waves(nodes: Sequence[str], graph: Graph = GRAPH) -> list[tuple[str, ...]]:
    """``nodes`` in activation waves: the graph's waves, and nodes it does not know in a first wave
    of their own (a test's or a user's extra node: it reads, so it goes before the plant)."""
    unknown = tuple(n for n in nodes if n not in graph)
    known = graph.activation_waves([n for n in nodes if n in graph])
    return [w for w in (unknown, *known) if w]


def bring_up(nodes: Sequence[str], change: Change, graph: Graph = GRAPH) -> list[tuple[str, str]]:
    """Configure ``nodes``, then activate them wave by wave. Returns ``[(node, transition)]`` of the
    refusals (empty: every node is active); it stops at the first wave with one."""
    refused = change(list(nodes), "configure")
    if refused:
        return [(n, "configure") for n in refused]
    for wave in waves(nodes, graph):
        refused = change(list(wave), "activate")
        if refused:
            return [(n, "activate") for n in refused]
    return []


def bring_down(nodes: Sequence[str], state_of: Callable[[str], str], change: Change,
               graph: Graph = GRAPH) -> list[tuple[str, str]]:
    """Take each node back to unconfigured from where it is (active: deactivate, then cleanup;
    inactive: cleanup), the plant's wave first. Returns ``[(node, transition)]`` of the refusals."""
    refused: list[tuple[str, str]] = []
    for wave in reversed(waves(nodes, graph)):
        for node in wave:
            state = state_of(node)
            if state == "active":
                if change([node], "deactivate"):
                    refused.append((node, "deactivate"))
                    continue
                state = "inactive"
            if state == "inactive" and change([node], "cleanup"):
                refused.append((node, "cleanup"))
    return refused
