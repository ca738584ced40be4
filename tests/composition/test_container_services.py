"""Nodes composed in one container keep their own parameter services and diagnostics timers.

The container (its loop in a thread of the test's process) hosts the controller and the planner;
a client in a second rclpy context, as another process would, sets and reads their parameters
through the standard services and listens to /diagnostics.
"""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from fxts_controller.node import ControllerNode
from fxts_planner.node import PlannerNode
from fxts_ros import qos, topics
from fxts_ros.container import Container
from fxts_ros.process import loop_for
from fxts_ros.stop import StopSignals

@pytest.fixture
def composed(ros_domain: int):  # noqa: ANN201
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    container = Container(context=ctx)
    ctl = container.add(ControllerNode)
    planner = container.add(PlannerNode)
    container.wire()
    assert container.bring_up() is None
    stop = StopSignals()  # not entered: the test sets it
    loop = threading.Thread(target=loop_for(container).run, args=(stop,), daemon=True)
    loop.start()
    yield ctl, planner
    stop.requested = True
    loop.join(5)
    container.finish()
    container.destroy()
    rclpy.shutdown(context=ctx)


@pytest.fixture
def client(ros_domain: int):  # noqa: ANN201
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = rclpy.create_node("outside_client", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    yield node, executor
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def _call(node, executor, srv_type, name: str, request):  # noqa: ANN001, ANN202
    cli = node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=20.0), name
    future = cli.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=20.0)
    assert future.done(), f"{name} did not answer"
    return future.result()


def test_each_composed_node_answers_its_own_parameter_services(composed, client) -> None:
    ctl, planner = composed
    node, executor = client
    good = Parameter("mode", Parameter.Type.STRING, "exponential").to_parameter_msg()
    bad = Parameter("w_delta", Parameter.Type.DOUBLE, -1.0).to_parameter_msg()
    res = _call(node, executor, SetParameters, "/fxts_controller/set_parameters",
                SetParameters.Request(parameters=[good, bad]))
    assert [r.successful for r in res.results] == [True, False]
    assert "w_delta" in res.results[1].reason
    assert ctl.settings.mode == "exponential"  # the accepted change reached the running node
    got = _call(node, executor, GetParameters, "/fxts_planner/get_parameters",
                GetParameters.Request(names=["horizon", "period_s"]))
    assert [v.integer_value for v in got.values[:1]] == [planner.planner.settings.horizon]
    assert got.values[1].double_value == pytest.approx(0.2)


def test_each_composed_node_publishes_its_diagnostics_on_its_timer(composed, client) -> None:
    node, executor = client
    seen: set[str] = set()
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: seen.update(st.name for st in m.status), qos.DIAGNOSTICS)
    deadline = time.monotonic() + 20.0
    while not {"/fxts_controller", "/fxts_planner"} <= seen and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    assert {"/fxts_controller", "/fxts_planner"} <= seen, seen
