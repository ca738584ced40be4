"""The topics a recording holds: the known ones subscribed up front, the ROS-wide ones every graph
shares, and what the recorder keeps about each (from DDS or from the in-process bus)."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from fxts_ros import qos, topics
from fxts_ros.graph import GRAPH, Graph

__all__ = ["SHARED_TOPICS", "DdsTopic", "LocalTopic", "import_type", "known_topics"]


_DURABILITY = {"step": qos.STREAM.durability, "period": qos.REFERENCE.durability,
               "slow": qos.DIAGNOSTICS.durability}
"""What the graph's publishers offer, by rate (:mod:`fxts_ros.qos`)."""


def known_topics(namespace: str = "/", graph: Graph = GRAPH) -> dict[str, tuple[str, DurabilityPolicy]]:
    """Topics subscribed up front: ``{absolute name: (type, durability their publishers offer)}``:
    every stream of the graph (relative ones under ``namespace``) and the ROS-wide topics."""

    def absolute(name: str) -> str:
        return name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"

    out = {absolute(s.topic): (s.type_name, _DURABILITY[s.rate]) for s in graph.streams()}
    return {**out, **{name: (type_name, durability) for name, (type_name, durability) in SHARED_TOPICS.items()}}


SHARED_TOPICS = {
    topics.CLOCK: ("rosgraph_msgs/msg/Clock", qos.STREAM.durability),
    topics.DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", qos.DIAGNOSTICS.durability),
    "/rosout": ("rcl_interfaces/msg/Log", DurabilityPolicy.TRANSIENT_LOCAL),
    "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", DurabilityPolicy.VOLATILE),
}
"""The ROS-wide topics every graph on a domain shares, whatever its namespace."""


def import_type(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


@dataclass
class DdsTopic:
    """A topic taken from DDS: its subscription (and the ones it replaces), and what was written."""

    name: str
    type_name: str
    sub: Any
    reliability: ReliabilityPolicy
    durability: DurabilityPolicy
    count: int = 0
    retired: list[Any] = field(default_factory=list)
    """Subscriptions replaced by ``sub`` that still receive until the new one has matched."""
    written: set[tuple[int, int]] | None = None
    """(source timestamp, publication sequence number) of what was written since a re-subscription;
    None when there is nothing to de-duplicate."""
    resubscribed_at: float = 0.0
    matched_at: float | None = None
    retired_newest_ns: int | None = None
    """Once the retired subscriptions are gone: the newest source timestamp written while more than
    one subscription received (set until then: None)."""

    def subscriptions(self) -> list[Any]:
        return [*self.retired, self.sub]


@dataclass
class LocalTopic:
    """A topic published in this process: its messages come from the bus, serialised once."""

    name: str
    type_name: str
    count: int = 0
    kind: str = ""
    """``diagnostics``, ``clock`` or empty: what else the recorder reads from it."""
