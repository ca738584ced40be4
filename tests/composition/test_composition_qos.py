"""What the container offers outside DDS readers when it hosts the whole graph, recorder included.

Every outside reader is then a tool, which may lose its own copies: the writers of deep streams
keep a short history for it (``OUTSIDE_DEPTH``), so that a reliable tool that lags cannot make a
writer repair thousands of samples (which once made the loop four times slower). When the
container hosts only part of the graph, the other processes hold graph nodes and the recorder,
which must get everything: the writers keep their full depth.
"""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context

from fxts_ros import qos, topics
from fxts_ros.container import OUTSIDE_DEPTH, Container
from segway_sim.node import SegwaySimNode


@pytest.mark.parametrize(("outside_are_tools", "depth"), [(True, OUTSIDE_DEPTH), (False, qos.STREAM_DEPTH)])
def test_the_state_writer_keeps_a_short_history_only_where_outside_readers_are_tools(
        ros_domain: int, outside_are_tools: bool, depth: int) -> None:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    container = Container(context=ctx, outside_are_tools=outside_are_tools)
    try:
        container.add(SegwaySimNode)
        container.wire()
        assert container.bring_up() is None
        (state,) = container.bus.outlets("/" + topics.STATE)
        assert OUTSIDE_DEPTH < qos.STREAM_DEPTH == qos.STREAM.depth
        assert state.publisher.qos_profile.depth == depth
        assert state.publisher.qos_profile.reliability == qos.STREAM.reliability  # still reliable
    finally:
        container.destroy()
        rclpy.shutdown(context=ctx)
