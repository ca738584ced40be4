"""The topics a recording holds: the known ones subscribed up front and the ROS-wide ones every
graph shares (what the recorder keeps about each: :mod:`fxts_bag.subscriptions`,
:mod:`fxts_bag.bag_writer`)."""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.qos import DurabilityPolicy

from fxts_ros import qos, topics
from fxts_ros.graph import GRAPH, SHIPPED, Graph

__all__ = ["SHARED_TOPICS", "import_type", "known_topics", "latched_topics"]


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


def latched_topics(namespace: str = "/") -> set[str]:
    """The topics published once, or once a period, transient local, of every role the stack ships
    (the paper's graph, the sensor, the estimator, the frames): the plans, the planning instants'
    states, the URDF. A viewer that comes later still wants the latest of each."""
    prefix = namespace.rstrip("/")
    return {s.topic if s.topic.startswith("/") else f"{prefix}/{s.topic}" for s in SHIPPED.streams() if s.rate == "period"}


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
