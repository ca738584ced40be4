"""QoS profiles in rosbag2's ``offered_qos_profiles`` YAML (metadata version 9, Jazzy), both ways.

The recorder writes the profiles its publishers offered (from ``get_publishers_info_by_topic``)
into each MCAP channel's metadata; replay reads them back to publish with the same reliability
and durability.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import yaml
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

_NS = 1_000_000_000


def _duration(d: Duration) -> dict[str, int]:
    ns = d.nanoseconds
    return {"sec": ns // _NS, "nsec": ns % _NS}


def _name(policy: Any) -> str:
    return policy.name.lower() if hasattr(policy, "name") else str(policy)


def profile_dict(qos: QoSProfile) -> dict[str, Any]:
    """One profile as rosbag2 (v9) writes it: policy names in lower case, durations as sec/nsec."""
    return {
        "history": _name(qos.history),
        "depth": int(qos.depth),
        "reliability": _name(qos.reliability),
        "durability": _name(qos.durability),
        "deadline": _duration(qos.deadline),
        "lifespan": _duration(qos.lifespan),
        "liveliness": _name(qos.liveliness),
        "liveliness_lease_duration": _duration(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def dump(profiles: Iterable[QoSProfile]) -> str:
    """The ``offered_qos_profiles`` string of a channel (empty when no publisher is known)."""
    items = [profile_dict(q) for q in profiles]
    return yaml.safe_dump(items, sort_keys=False).strip() if items else ""


def _policy(enum: Any, value: Any, default: Any) -> Any:
    try:
        return enum(value) if isinstance(value, int) else enum[str(value).upper()]
    except (KeyError, ValueError):
        return default


def load_first(text: str) -> QoSProfile | None:
    """The first profile of an ``offered_qos_profiles`` string as a publishing QoS, or None.

    History is KEEP_ALL whatever was recorded: replay must deliver every message, and a
    reliable KEEP_ALL writer blocks rather than overwrite what a slow reader has not taken.
    """
    if not text:
        return None
    items = yaml.safe_load(text)
    if not items:
        return None
    item = items[0]
    reliability = _policy(ReliabilityPolicy, item.get("reliability"), ReliabilityPolicy.RELIABLE)
    if reliability not in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        reliability = ReliabilityPolicy.RELIABLE
    durability = _policy(DurabilityPolicy, item.get("durability"), DurabilityPolicy.VOLATILE)
    if durability not in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL):
        durability = DurabilityPolicy.VOLATILE
    liveliness = _policy(LivelinessPolicy, item.get("liveliness"), LivelinessPolicy.AUTOMATIC)
    if liveliness not in (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC):
        liveliness = LivelinessPolicy.AUTOMATIC
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=reliability,
        durability=durability,
        liveliness=liveliness,
    )
