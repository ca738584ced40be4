"""The controller and planner in realtime, hosted in-process next to a scripted plant.

A container in the test's own process (its own rclpy context and domain) hosts the real nodes and
a scripted component that publishes states and plans through the in-process bus, so bursts and
out-of-sequence states arrive exactly as scripted, with no DDS timing involved. The planner reads
the scripted states as it would a full-rate state stream remapped onto its boundary-state input;
in realtime it solves in a process of its own, so its plans are waited for.
"""

from __future__ import annotations

import math
import time

import pytest
import rclpy
from fxts_msgs.msg import PlannerReference, SegwayState, VoltageCommand
from rclpy.context import Context

from fxts_controller.node import ControllerNode
from fxts_planner.node import PlannerNode
from fxts_ros import qos, topics
from fxts_ros.component import Component
from fxts_ros.container import Container

DT_NS = 100_000  # 10 kHz
PERIOD_NS = 200_000_000  # T = 0.2 s


class ScriptedPlant(Component):
    """Publishes what the test says; keeps every command and plan it receives."""

    def __init__(self, *, host: Container) -> None:
        super().__init__("scripted_plant", host=host)
        self.states = self.stream_publisher(SegwayState, topics.STATE, qos.STREAM)
        self.boundary = self.stream_publisher(SegwayState, topics.BOUNDARY_STATE, qos.REFERENCE)
        self.refs = self.stream_publisher(PlannerReference, topics.REFERENCE, qos.REFERENCE)
        self.cmds: list[VoltageCommand] = []
        self.plans: list[PlannerReference] = []
        self.stream_subscription(VoltageCommand, topics.VOLTAGE, self.cmds.append, qos.STREAM_SUB)
        self.stream_subscription(PlannerReference, topics.REFERENCE, self.plans.append, qos.REFERENCE)

    def state(self, step: int, *, t_ns: int | None = None, x: tuple[float, ...] = (0.01, 0.0, 0.01, 0.0)) -> None:
        t = step * DT_NS if t_ns is None else t_ns
        m = SegwayState(step=step, p=x[0], v=x[1], theta=x[2], omega=x[3], lockstep=False)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
        m.header.frame_id = "base_link"
        self.states.publish(m)
        self.boundary.publish(m)

    def plan(self, period: int) -> None:
        r = PlannerReference(period=period, step=period * 2000, period_s=0.2, z_reset=[0.0] * 4,
                             z_target=[0.0] * 4, u_m=0.5, feasible=True)
        r.header.stamp.sec, r.header.stamp.nanosec = divmod(period * PERIOD_NS, 1_000_000_000)
        r.header.frame_id = "base_link"
        self.refs.publish(r)


@pytest.fixture
def hosted(request, ros_domain: int):  # noqa: ANN201
    """``(container, plant, node)``: the node class in ``request.param`` hosted in realtime."""
    ctx = Context()
    rclpy.init(args=["--ros-args", "-p", "lockstep:=false"], context=ctx, domain_id=ros_domain)
    container = Container(context=ctx)
    plant = container.add(ScriptedPlant)
    node = container.add(request.param)
    container.wire()
    assert container.bring_up() is None
    yield container, plant, node
    container.destroy()
    rclpy.shutdown(context=ctx)


def _settle(container: Container, now: float = 0.0, *, until=None, timeout_s: float = 60.0) -> None:  # noqa: ANN001
    """Deliver and poll until nothing moves (one pass of the container's loop, repeated), and until
    ``until()`` (a plan from the planner's own process) within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        for _ in range(10):
            moved = container.bus.dispatch()
            for c in container.components:
                c.poll(now)
            if not (moved or container.bus.pending):
                break
        if until is None or until() or time.monotonic() > deadline:
            return
        time.sleep(0.001)


@pytest.mark.parametrize("hosted", [ControllerNode], indirect=True)
def test_realtime_controller_answers_only_the_newest_of_a_burst_and_ignores_what_goes_backwards(hosted) -> None:
    container, plant, ctl = hosted
    plant.plan(0)
    _settle(container)
    for k in range(5):  # five states arrive together: only the newest is answered
        plant.state(k)
    _settle(container)
    assert [int(c.step) for c in plant.cmds] == [4]
    assert ctl.diag.counters["superseded_states"] == 4
    assert all(math.isfinite(c.u) and abs(c.u) <= 25.0 for c in plant.cmds)
    # An old step, and a newer step with an older stamp: neither moves the stream forward.
    plant.state(3)
    plant.state(9, t_ns=2 * DT_NS)
    _settle(container)
    assert [int(c.step) for c in plant.cmds] == [4]
    assert ctl.diag.counters["ignored_states"] == 2
    plant.state(5)  # the next one in sequence is answered again
    _settle(container)
    assert [int(c.step) for c in plant.cmds] == [4, 5]


@pytest.mark.parametrize("hosted", [ControllerNode], indirect=True)
def test_realtime_controller_follows_the_stream_again_after_a_forged_jump_ahead(hosted) -> None:
    container, plant, ctl = hosted
    plant.plan(0)
    plant.state(10**6)  # a forged state far ahead, taken as the newest
    _settle(container)
    answered = len(plant.cmds)
    # The real stream goes on "behind" it: the first 100 states are ignored, then the controller
    # concludes that the held position was the outlier and follows the stream.
    for k in range(1, 103):
        plant.state(k)
        _settle(container)
    assert ctl.diag.counters["ignored_states"] == 100
    assert [int(c.step) for c in plant.cmds[answered:]] == [101, 102]


@pytest.mark.parametrize("hosted", [PlannerNode], indirect=True)
def test_realtime_planner_plans_on_the_first_state_at_or_after_each_boundary(hosted) -> None:
    container, plant, planner = hosted
    plant.state(0)  # on the boundary of period 0
    _settle(container, until=lambda: len(plant.plans) == 1)
    plant.state(1999)  # still period 0: nothing
    plant.state(2003)  # period 1, 0.3 ms after its boundary: planned, and counted late
    plant.state(2004)  # period 1 again: nothing
    _settle(container, until=lambda: len(plant.plans) == 2)
    assert [(int(p.period), int(p.step)) for p in plant.plans] == [(0, 0), (1, 2003)]
    assert planner.diag.counters["late_periods"] == 1
    assert planner.diag.counters["plans"] == 2
    # Its latency is reported with the plan (the solve time), and kept as the worst seen.
    assert all(0 < p.solve_time_s < 0.2 for p in plant.plans)
    assert float(planner.diag.counters["max_solve_ms"]) == pytest.approx(
        max(p.solve_time_s for p in plant.plans) * 1e3, abs=1e-3)
