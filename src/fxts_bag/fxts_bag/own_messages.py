"""Which messages on a domain belong to a run under a namespace (what its recorder keeps).

Two runs on one ROS domain under ``/robot1`` and ``/robot2`` have their own topics
(``/robot1/segway/state``, ...) but share the ROS-wide ones. The recorder of ``/robot1``
therefore records

* topics under ``/robot1`` only (and, in the root namespace, every topic, as before; runs that
  share a domain id have namespaces that do not nest, :func:`fxts_ros.domain.reserve_domain_id`);
* on ``/diagnostics``, ``/rosout`` and ``/parameter_events``, only messages of nodes under
  ``/robot1`` itself: each such message names its node (a ``DiagnosticStatus.name``, a ``Log.name``,
  the logger ``robot1.segway_sim``, a ``ParameterEvent.node``);
* on ``/clock``, which names nobody, only what publishers under ``/robot1`` send when it can tell
  them apart: in a composed run the plant's clock comes in-process and another run's plant is
  never subscribed; a recorder in a process of its own (``--isolated``) receives every
  ``/clock`` of the domain, as any ROS node would (give such runs their own domain id).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from rclpy.serialization import deserialize_message

from fxts_bag.recorded_topics import SHARED_TOPICS
from fxts_ros import topics

__all__ = ["in_namespace", "owner_filter", "owners_known", "published_by_the_run", "publishers_in"]

SHARED = tuple(SHARED_TOPICS)


def _prefix(namespace: str) -> str:
    return namespace.rstrip("/") + "/"


def in_namespace(topic: str, namespace: str) -> bool:
    """Whether a run in ``namespace`` records ``topic`` at all."""
    return namespace == "/" or topic.startswith(_prefix(namespace)) or topic in SHARED


def publishers_in(infos: Iterable[Any], namespace: str) -> int:
    """How many of the publishers ``infos`` (rclpy TopicEndpointInfo) are nodes of ``namespace``
    (exactly: a node under ``/robot1/arm`` is not one of ``/robot1``'s)."""
    if namespace == "/":
        return sum(1 for _ in infos)
    return sum(1 for i in infos if i.node_namespace.rstrip("/") == namespace.rstrip("/"))


def published_by_the_run(infos: Iterable[Any], namespace: str) -> bool:
    """Whether a node of ``namespace`` itself (not of one under it) publishes the topic: a topic
    that only a guest publishes (``launch.py node ... --namespace /shadow`` beside a root run) is the
    guest's, not the run's."""
    ns = namespace.rstrip("/")
    return any(i.node_namespace.rstrip("/") == ns for i in infos)


UNKNOWN_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"
"""What rmw reports as an endpoint's node namespace before that node's own announcement arrived."""


def owners_known(infos: Iterable[Any]) -> bool:
    """Whether every publisher of ``infos`` is known by its node (a participant's endpoints can be
    discovered before the participant tells which node they belong to)."""
    return not any(i.node_namespace.startswith(UNKNOWN_NAMESPACE) for i in infos)


def owner_filter(topic: str, namespace: str, msg_type: Any) -> Callable[[bytes], bool] | None:
    """For a shared topic that names its nodes, a test of a serialised message: whether a node of
    ``namespace`` sent it. None when every message is kept (the root namespace, other topics)."""
    if namespace == "/":
        return None
    prefix = _prefix(namespace)
    if topic == topics.DIAGNOSTICS:
        def node_names(msg: Any) -> list[str]:
            return [st.name for st in msg.status]
    elif topic == "/rosout":
        def node_names(msg: Any) -> list[str]:
            return ["/" + msg.name.replace(".", "/")]  # the logger of /robot1/segway_sim: robot1.segway_sim
    elif topic == "/parameter_events":
        def node_names(msg: Any) -> list[str]:
            return [msg.node]
    else:
        return None

    def ours(data: bytes) -> bool:
        try:
            names = node_names(deserialize_message(data, msg_type))
        except Exception:  # noqa: BLE001 - a malformed message names nobody of ours
            return False
        return bool(names) and all(n.startswith(prefix) and "/" not in n[len(prefix):] for n in names)

    return ours
