"""The topics a recording holds: the known ones subscribed up front and the ROS-wide ones every
graph shares (what the recorder keeps about each: :mod:`fxts_bag.subscriptions`,
:mod:`fxts_bag.bag_writer`)."""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.qos import DurabilityPolicy

from fxts_ros import qos, topics

__all__ = ["SHARED_TOPICS", "import_type", "known_topics"]


def known_topics(namespace: str = "/") -> dict[str, tuple[str, DurabilityPolicy]]:
    """Topics subscribed up front: ``{absolute name: (type, durability their publishers offer)}``;
    our relative topics under ``namespace``, the ROS-wide ones as they are."""

    def absolute(name: str) -> str:
        return name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"

    return {
        absolute(topics.STATE): ("fxts_msgs/msg/SegwayState", qos.STREAM.durability),
        absolute(topics.VOLTAGE): ("fxts_msgs/msg/VoltageCommand", qos.STREAM.durability),
        absolute(topics.CONTROLLER_STATUS): ("fxts_msgs/msg/ControllerStatus", qos.STREAM.durability),
        absolute(topics.REFERENCE): ("fxts_msgs/msg/PlannerReference", qos.REFERENCE.durability),
        **{name: (type_name, durability) for name, (type_name, durability) in SHARED_TOPICS.items()},
    }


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
