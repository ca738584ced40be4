"""The in-process bus: who gets what, when and in which order, and a raising callback named."""

from __future__ import annotations

import threading

import pytest
import rclpy
from fxts_msgs.msg import SegwayState, VoltageCommand
from rclpy.context import Context
from rclpy.serialization import deserialize_message

from fxts_ros import qos
from fxts_ros.cdr import LAYOUTS
from fxts_ros.intra import Bus, ComponentError, Forwarder, Outlet, Route, Tap
from fxts_ros.samples import FRAME_ID, StateSample


@pytest.fixture
def node(ros_domain: int):  # noqa: ANN201
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    n = rclpy.create_node("bus_test", context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def test_in_process_subscribers_get_the_object_the_tap_gets_its_cdr_nothing_goes_to_dds(node) -> None:  # noqa: ANN001
    bus = Bus()
    out = Outlet(bus, node.create_publisher(SegwayState, "segway/state", qos.STREAM), owner="/plant")
    got: list[tuple[str, object]] = []
    bus.add_route(Route(out.topic, lambda m: got.append(("a", m)), "/a"))
    bus.add_route(Route(out.topic, lambda m: got.append(("b", m)), "/b"))
    tapped: list[tuple[Outlet, bytes, int]] = []
    bus.taps.append(Tap(tapped.append, "/recorder"))
    msg = SegwayState(step=7, p=1.5)
    out.publish(msg)
    # Message subscribers get the object after the publishing callback returns; the recorder
    # gets the CDR inside publish.
    assert got == [] and bus.pending and len(tapped) == 1
    assert bus.dispatch() == 2
    assert got == [("a", msg), ("b", msg)] and got[0][1] is msg
    (outlet, data, t_ns), = tapped
    assert outlet is out and t_ns > 0 and deserialize_message(data, SegwayState) == msg
    assert out.count == 1 and out.outside_subscribers() == 0
    assert out.subscriber_count() == 3  # two routes and the recorder
    assert sorted(out.local_reader_names()) == ["/a", "/b", "/recorder"]
    assert not bus.is_echo(out.topic, data)  # nothing was sent to DDS


def test_a_sample_is_handed_over_inside_publish_and_a_message_reader_gets_the_same_values(node) -> None:  # noqa: ANN001
    bus = Bus()
    out = Outlet(bus, node.create_publisher(SegwayState, "segway/state", qos.STREAM), owner="/plant")
    samples: list[StateSample] = []
    msgs: list[SegwayState] = []
    bus.add_route(Route(out.topic, samples.append, "/controller"), direct=True)
    bus.add_route(Route(out.topic, msgs.append, "/user_node"))
    tapped: list[tuple[Outlet, bytes, int]] = []
    bus.taps.append(Tap(tapped.append, "/recorder"))
    sample = StateSample(1_200_000_000, 12000, 0.5, -0.25, 0.125, 2.0, 3.5, True, FRAME_ID)
    out.publish_sample(sample)
    assert samples == [sample] and msgs == []  # the sample at once, the message when dispatched
    bus.dispatch()
    (msg,) = msgs
    assert LAYOUTS[SegwayState].from_msg(msg) == sample
    assert deserialize_message(tapped[0][1], SegwayState) == msg
    assert out.subscriber_count() == 3


def test_what_a_callback_publishes_is_delivered_in_the_same_dispatch_in_order(node) -> None:  # noqa: ANN001
    bus = Bus()
    state = Outlet(bus, node.create_publisher(SegwayState, "segway/state", qos.STREAM), owner="/plant")
    cmd = Outlet(bus, node.create_publisher(VoltageCommand, "segway/voltage", qos.STREAM), owner="/ctl")
    order: list[str] = []

    def controller(m: SegwayState) -> None:
        order.append(f"state {m.step}")
        cmd.publish(VoltageCommand(step=m.step))

    bus.add_route(Route(state.topic, controller, "/ctl"))
    bus.add_route(Route(cmd.topic, lambda m: order.append(f"cmd {m.step}"), "/plant"))
    for k in range(3):
        state.publish(SegwayState(step=k))
    assert bus.dispatch() == 6
    assert order == ["state 0", "state 1", "state 2", "cmd 0", "cmd 1", "cmd 2"]


def test_a_raising_callback_is_named_and_the_queue_keeps_the_rest(node) -> None:  # noqa: ANN001
    bus = Bus()
    out = Outlet(bus, node.create_publisher(SegwayState, "segway/state", qos.STREAM), owner="/plant")

    def broken(_m: SegwayState) -> None:
        raise ZeroDivisionError("boom")

    later: list[int] = []
    bus.add_route(Route(out.topic, broken, "/broken_node"))
    bus.add_route(Route(out.topic, lambda m: later.append(m.step), "/fine"))
    out.publish(SegwayState(step=1))
    with pytest.raises(ComponentError) as err:
        bus.dispatch()
    assert err.value.node == "/broken_node" and "ZeroDivisionError: boom" in str(err.value)
    assert bus.pending and later == []


def test_bytes_sent_to_dds_are_recognised_as_echoes_within_the_writers_depth() -> None:
    bus = Bus()
    bus.sent_to_dds("/t", b"one")
    assert bus.is_echo("/t", b"one") and not bus.is_echo("/t", b"two") and not bus.is_echo("/u", b"one")
    for k in range(qos.STREAM_DEPTH):
        bus.sent_to_dds("/t", k.to_bytes(8, "little"))
    assert not bus.is_echo("/t", b"one")  # forgotten once the writer's history is past it too
    assert bus.is_echo("/t", (qos.STREAM_DEPTH - 1).to_bytes(8, "little"))


class _GatedPublisher:
    """A publisher whose ``publish`` blocks until ``release`` is set (a DDS write that takes long)."""

    def __init__(self) -> None:
        self.release = threading.Event()
        self.published: list[bytes] = []

    def publish(self, data: bytes) -> None:
        self.release.wait()
        self.published.append(data)


def test_the_forwarder_flush_returns_once_everything_put_is_handed_to_dds() -> None:
    fwd = Forwarder()
    pub = _GatedPublisher()
    for k in range(3):
        fwd.put(pub, bytes([k]))  # type: ignore[arg-type]
    # Not handed over yet: a wait for acknowledgements now would cover none of them.
    assert not fwd.flush(0.05)
    pub.release.set()
    assert fwd.flush(5.0)
    assert pub.published == [b"\x00", b"\x01", b"\x02"]
    fwd.close()
    assert Forwarder().flush(0.0)  # nothing put: nothing to wait for
