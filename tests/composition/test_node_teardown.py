"""A hosted node destroyed with its container is gone from the domain, its lifecycle services too.

rclpy's lifecycle mixin leaves a node's state machine, which holds the node's handle, to the
garbage collector: the node and its services outlived ``rclpy.shutdown`` of their context, and a
later run on the same domain id in the same process sent its transitions to the ghost (seen: an
in-process run that failed with three nodes that 'did not answer configure').
"""

from __future__ import annotations

import time

import rclpy
from rclpy.context import Context

from fxts_controller.node import ControllerNode
from fxts_planner.node import PlannerNode
from fxts_ros.container import Container
from segway_sim.node import SegwaySimNode

HOSTED = {"segway_sim", "fxts_planner", "fxts_controller"}
ANNOUNCEMENT_PERIOD_S = 3.0


def _names(node) -> set[str]:  # noqa: ANN001
    return {name for name, _ns in node.get_node_names_and_namespaces()}


def test_nodes_destroyed_with_their_container_leave_the_domain(ros_domain: int) -> None:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    container = Container(context=ctx)
    nodes = [container.add(factory) for factory in (SegwaySimNode, PlannerNode, ControllerNode)]
    container.wire()
    assert container.bring_up() is None
    container.finish()
    container.destroy()
    rclpy.shutdown(context=ctx)

    # A witness that lives, and a probe that looks once it has discovered the witness and then
    # for one more participant announcement period of Fast DDS (3 s): a ghost, whose participant
    # only answers announcements, was seen 2.5 s after the witness.
    witness_ctx, probe_ctx = Context(), Context()
    rclpy.init(context=witness_ctx, domain_id=ros_domain)
    rclpy.init(context=probe_ctx, domain_id=ros_domain)
    witness = rclpy.create_node("witness", context=witness_ctx)
    probe = rclpy.create_node("probe", context=probe_ctx)
    try:
        deadline = time.monotonic() + 30.0
        while "witness" not in _names(probe):
            assert time.monotonic() < deadline, "the probe never discovered the witness"
            time.sleep(0.05)
        time.sleep(ANNOUNCEMENT_PERIOD_S + 2.0)
        assert _names(probe) & HOSTED == set()
        assert not [s for s, _t in probe.get_service_names_and_types() if s.endswith("/change_state")]
        assert [n.lifecycle_state for n in nodes] == ["destroyed"] * 3  # gone, though still referenced here
    finally:
        witness.destroy_node()
        probe.destroy_node()
        rclpy.shutdown(context=witness_ctx)
        rclpy.shutdown(context=probe_ctx)
