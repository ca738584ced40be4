"""Deactivating a node mid-run holds the run; activating it again resumes the same trajectory.

The plant, planner and controller are hosted in-process in lockstep and driven step by step (as
the container's loop drives them). Each is deactivated once: the plant half-way (it makes no
step while inactive, whatever the others do), the planner just before a boundary (the plant
waits there for the plan) and the controller mid-period (the plant waits for its command). Once
activated again each takes what came while it was inactive, the run goes on, and its trajectory
is the one-process closed loop's, bit for bit, as if nothing had paused.
"""

from __future__ import annotations

import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.lifecycle import TransitionCallbackReturn

from fxts_analysis.closed_loop import LoopSettings, run_closed_loop
from fxts_controller.node import ControllerNode
from fxts_planner.node import PlannerNode
from fxts_ros.container import Container
from segway_sim.node import SegwaySimNode

DURATION_S = 0.4
STEPS = 4000


def _drive(container: Container, until, max_rounds: int = 200_000) -> None:  # noqa: ANN001
    """The container's loop, one round at a time, until ``until()``."""
    for _ in range(max_rounds):
        if until():
            return
        container.bus.dispatch()
        now = time.monotonic()
        for c in container.components:
            if not c.done:
                c.poll(now)
                if container.bus.pending:
                    container.bus.dispatch()
    raise AssertionError("the run did not get there")


def test_a_deactivated_plant_holds_and_resumes_the_same_trajectory(ros_domain: int) -> None:
    ctx = Context()
    rclpy.init(args=["--ros-args", "-p", f"segway_sim:duration_s:={DURATION_S}"], context=ctx, domain_id=ros_domain)
    container = Container(context=ctx)
    try:
        plant = container.add(SegwaySimNode)
        planner = container.add(PlannerNode)
        controller = container.add(ControllerNode)
        container.wire()
        assert container.bring_up() is None

        def rounds(n: int) -> None:  # the others go on being polled while one is paused
            for _ in range(n):
                container.bus.dispatch()
                for c in container.components:
                    c.poll(time.monotonic())

        _drive(container, lambda: plant._k >= 1234)  # noqa: SLF001
        assert plant.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        k, x = plant._k, plant._x  # noqa: SLF001
        rounds(2000)
        assert (plant._k, plant._x) == (k, x)  # noqa: SLF001
        assert plant.lifecycle_state == "inactive"
        assert plant.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert plant.lifecycle_state == "active"

        _drive(container, lambda: plant._k >= 1995)  # noqa: SLF001
        assert planner.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        _drive(container, lambda: plant._k >= 2000)  # noqa: SLF001
        rounds(500)
        assert plant._k == 2000  # noqa: SLF001  # waiting at the boundary for the plan
        assert planner.trigger_activate() == TransitionCallbackReturn.SUCCESS

        _drive(container, lambda: plant._k >= 3100)  # noqa: SLF001
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        rounds(500)
        assert plant._k in (3100, 3101)  # noqa: SLF001  # waiting for the command
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        _drive(container, lambda: plant.done)
        final = np.array(plant._x)  # noqa: SLF001
        stale = controller.diag.counters["status_stale_reference"]
    finally:
        container.finish()
        container.destroy()
        rclpy.shutdown(context=ctx)
    reference = run_closed_loop(LoopSettings(duration_s=DURATION_S))
    assert plant._k == STEPS  # noqa: SLF001
    assert np.array_equal(final, reference.x[STEPS])
    assert stale == 0
