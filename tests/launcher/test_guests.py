"""A run records its own topics and the graph's, not the topics of a guest that joined it under a
namespace of its own (``launch.py node ... --namespace /shadow``), unless asked to."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from fxts_bag.subscriptions import Subscriptions


class _Graph:
    """What the recorder's node sees of the ROS graph: topics, and who publishes them."""

    def __init__(self, topics: dict[str, tuple[str, str]]) -> None:
        self._topics = topics  # name -> (type, namespace of its publisher)

    def get_topic_names_and_types(self):  # noqa: ANN201
        return [(name, [type_name]) for name, (type_name, _ns) in self._topics.items()]

    def count_publishers(self, name: str) -> int:
        return len(self.get_publishers_info_by_topic(name))

    def get_publishers_info_by_topic(self, name: str):  # noqa: ANN201
        _type, ns = self._topics[name]
        return [SimpleNamespace(node_namespace=ns, qos_profile=SimpleNamespace(
            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))]


def _subscribed(namespace: str, *, guests: bool) -> list[str]:
    node = _Graph({
        "/segway/voltage": ("fxts_msgs/msg/VoltageCommand", "/shadow"),  # a guest on the run's own topic
        "/shadow/segway/voltage": ("fxts_msgs/msg/VoltageCommand", "/shadow"),  # the guest's own
        "/shadow/fxts/controller_status": ("fxts_msgs/msg/ControllerStatus", "/shadow"),
        "/my_tool/out": ("std_msgs/msg/String", "/"),  # a node of the run's namespace: recorded
    })
    bus = SimpleNamespace(outlets=lambda _name: [])
    subs = Subscriptions(node, bus=bus, host=None, namespace=namespace, depth=0, lane=None, guests=guests)
    made: list[str] = []
    subs._subscribe = lambda name, *_a: made.append(name)  # noqa: SLF001 - the rule, not DDS
    subs.poll_graph()
    return sorted(made)


def test_a_guests_topics_are_not_recorded_the_runs_own_and_the_graphs_are() -> None:
    assert _subscribed("/", guests=False) == ["/my_tool/out", "/segway/voltage"]


@pytest.mark.parametrize("namespace", ["/"])
def test_record_guests_records_them_too(namespace: str) -> None:
    assert _subscribed(namespace, guests=True) == ["/my_tool/out", "/segway/voltage", "/shadow/fxts/controller_status",
                                                   "/shadow/segway/voltage"]


def test_a_publisher_whose_node_is_not_discovered_yet_is_looked_at_again() -> None:
    # DDS lists a participant's endpoints before the participant says which node they belong to:
    # rmw reports them under an unknown namespace. The topic is neither the run's nor a guest's
    # yet; once the node is known, it is recorded (it was never looked at again: a node added to
    # the graph lost its whole topic in 3 of 6 isolated runs).
    topics = {"/my_tool/out": ("std_msgs/msg/String", "_NODE_NAMESPACE_UNKNOWN_")}
    subs = Subscriptions(_Graph(topics), bus=SimpleNamespace(outlets=lambda _name: []), host=None, namespace="/",
                         depth=0, lane=None)
    made: list[str] = []
    subs._subscribe = lambda name, *_a: made.append(name)  # noqa: SLF001 - the rule, not DDS
    subs.poll_graph()
    assert made == []
    topics["/my_tool/out"] = ("std_msgs/msg/String", "/")
    subs.poll_graph()
    assert made == ["/my_tool/out"]


def test_a_remote_publisher_beside_this_process_ones_is_subscribed_once_its_node_is_known() -> None:
    # A run under /robot: /diagnostics from this process's nodes comes over the in-process bus; a planner on another
    # host adds a publisher, first listed under an unknown node: the topic is looked at again until
    # it is known, then subscribed over DDS (a remote planner's diagnostics were never recorded).
    class Two(_Graph):
        def get_publishers_info_by_topic(self, name: str):  # noqa: ANN202
            local = super().get_publishers_info_by_topic(name)
            return [*local, *(SimpleNamespace(node_namespace=self.remote, qos_profile=local[0].qos_profile)
                              for _ in range(1))]

    node = Two({"/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", "/robot")})
    node.remote = "_NODE_NAMESPACE_UNKNOWN_"
    bus = SimpleNamespace(outlets=lambda name: ["local"] if name == "/diagnostics" else [])
    subs = Subscriptions(node, bus=bus, host=None, namespace="/robot", depth=0, lane=None)
    subs._known = set()  # noqa: SLF001 - the graph's own topics are subscribed up front elsewhere
    made: list[str] = []
    subs._subscribe = lambda name, *_a: made.append(name)  # noqa: SLF001 - the rule, not DDS
    subs.poll_graph()
    assert made == []
    node.remote = "/robot"
    subs.poll_graph()
    assert made == ["/diagnostics"]
