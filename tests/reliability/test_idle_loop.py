"""A plant that has nothing to do waits: its loop does not spin a core.

A plant waiting, unconfigured, for its lifecycle manager (``launch.py node segway_sim --manual``, a
run's processes while it starts) or, active, for the readers its start gate names, is driven by the
step loop. It asks the plant when it can step next; the answer used to be "now", and the loop
polled it in a busy spin that took a whole core from the other processes of a starting run.
"""

from __future__ import annotations

import math
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from fxts_ros.container import Container
from fxts_ros.process import loop_for
from fxts_ros.stop import StopSignals
from segway_sim.node import SegwaySimNode

WATCHED_S = 1.0
GATE_CHECKS = WATCHED_S / 0.005
"""How often the start gate looks at its readers in that time (every 5 ms)."""


def test_a_plant_waiting_for_its_manager_or_its_readers_does_not_spin(ros_domain: int) -> None:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    container = Container(context=ctx)
    try:
        plant = container.add(SegwaySimNode)
        container.wire()
        assert plant.next_poll() == math.inf  # unconfigured: nothing until a lifecycle transition

        # Active, with a start gate that waits for a reader nobody starts.
        plant.set_parameters([Parameter("expected_subscribers", value=1), Parameter("start_timeout_s", value=60.0)])
        assert container.bring_up() is None
        polls = 0
        poll = plant.poll

        def counted(now: float) -> float:
            nonlocal polls
            polls += 1
            return poll(now)

        plant.poll = counted  # type: ignore[method-assign]
        stop = StopSignals()  # not entered: the test sets it
        loop = threading.Thread(target=loop_for(container).run, args=(stop,), daemon=True)
        loop.start()
        time.sleep(WATCHED_S)
        stop.requested = True
        loop.join(5)
        assert not loop.is_alive()
        assert plant.steps_made() == 0 and not plant.done  # still waiting for its reader
        # Polled about once a gate check (and once a pass of the event loop's waits), not in a spin
        # (which polled it hundreds of thousands of times a second).
        assert polls < 5 * GATE_CHECKS, polls
        due = plant.next_poll()
        assert due != 0.0 and math.isfinite(due)  # the gate's next look, not "now" (0) nor never
    finally:
        container.finish()
        container.destroy()
        rclpy.shutdown(context=ctx)
