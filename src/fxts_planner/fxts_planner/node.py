"""fxts_planner: the paper's MPC solved at every period boundary of simulated time.

A thin adapter around :class:`fxts_planner.mpc.MpcPlanner`, hosted by a container: it converts
the boundary state to an array, solves, and publishes the plan as a ``PlannerReference``
(docs/protocol.md).

It is a managed node (:mod:`fxts_ros.managed`): ``configure`` validates the parameters and builds
the MPC (milliseconds: the problem is parametrised once); ``activate`` opens its start gate and
plans; while not active it publishes nothing (the controller then holds its last reference, as
when the planner stalls: ``QP_STALE_REFERENCE``); ``cleanup`` drops the MPC and the periods seen.
"""

from __future__ import annotations

import math
from collections import deque
import struct
import time

import numpy as np
from fxts_msgs.msg import PlannerReference, SegwayState

from fxts_planner.mpc import MpcPlanner, MpcSettings
from fxts_planner.parameters import PARAMS, settings_from
from fxts_planner.status import OPTIMAL, SHIFTED
from fxts_ros import container, diagnostics, qos, topics
from fxts_ros.component import EARLY_MAX
from fxts_ros.container import Container
from fxts_ros.gate import Readers, StartGate
from fxts_ros.managed import ManagedComponent
from fxts_ros.timebase import ns_from_stamp, period_index, seconds_to_ns
from segway_sim.model import linearization

_PLAUSIBLE = 1e6  # a state entry beyond this is garbage (NaN is planned: INFEASIBLE, "non-finite state")
# A SegwayState in CDR: 4-byte encapsulation header (byte 1 is 0x01 for little-endian CDR),
# then header.stamp as int32 sec, uint32 nanosec.
_CDR_LE = 0x01
_STAMP = struct.Struct("<iI")




class PlannerNode(ManagedComponent):
    """Solves the MPC on period-boundary states and publishes PlannerReference."""

    def __init__(self, *, host: Container) -> None:
        super().__init__("fxts_planner", host=host)
        self.declare_table(PARAMS, settings_from, self._build)  # type: ignore[arg-type]
        self._pub = self.stream_publisher(PlannerReference, topics.REFERENCE, qos.REFERENCE, keep_history=True)
        # While inactive the newest state is held and taken at activation (the boundary state a
        # lockstep plant waits on while the planner is paused).
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, wanted_cdr=self._wanted_cdr,
                                 while_inactive="latest")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.published[topics.REFERENCE] = 0
        self.diag.counters.update(
            plans=0, optimal=0, shifted=0, infeasible=0, max_solve_ms=0.0, late_periods=0, ignored_states=0
        )
        self.planner: MpcPlanner | None = None
        self._period_ns = seconds_to_ns(MpcSettings().period_s)
        self._last_reason = ""
        self._configure_from(self.parameter_values())

    # -- lifecycle -------------------------------------------------------------------------
    def configure(self) -> None:
        """Validate the parameters together and build the MPC; forget any earlier run."""
        values = self.parameter_values()
        self._build(settings_from(values))
        self._configure_from(values)

    def _configure_from(self, values: dict[str, object]) -> None:
        self._lockstep = bool(values["lockstep"])
        self._expected = int(values["expected_subscribers"])  # type: ignore[call-overload]
        self._start_timeout_s = float(values["start_timeout_s"])  # type: ignore[arg-type]
        self._gate = StartGate(self, [Readers(self._pub, self._expected)], timeout_s=self._start_timeout_s)
        self._early: deque[SegwayState] = deque(maxlen=EARLY_MAX)  # before the gate opened: planned then
        self._last_period = -1
        self._resumed = False  # activated again: the next boundary is planned even if periods were missed

    def activate(self) -> None:
        self._resumed = self._last_period >= 0

    def cleanup(self) -> None:
        self._configure_from(self.parameter_values())
        self.planner = None

    def _build(self, settings: MpcSettings) -> None:
        a, b = linearization()
        self.planner = MpcPlanner(settings, a, b)
        self._period_ns = seconds_to_ns(settings.period_s)
        self.planner.reset()

    def _wanted_cdr(self, data: bytes) -> bool:
        # Through DDS only 1 state in T/dt (2000 at 10 kHz) matters: the stamp is read straight
        # from the CDR bytes and only those states are deserialised (in-process there is nothing
        # to deserialise).
        if data[1] != _CDR_LE:
            return True
        sec, nanosec = _STAMP.unpack_from(data, 4)
        i, on_boundary = period_index(sec * 1_000_000_000 + nanosec, self._period_ns)
        return i > self._last_period and (on_boundary or not self._lockstep)

    def _on_state(self, msg: SegwayState) -> None:
        # Called for every state (10 kHz nominal), of which only the boundary states matter.
        i, on_boundary = period_index(ns_from_stamp(msg.header.stamp), self._period_ns)
        if i <= self._last_period or (self._lockstep and not on_boundary):
            return
        if not self._gate.is_open:
            self._early.append(msg)
            return
        x = (msg.p, msg.v, msg.theta, msg.omega)
        skipped = self._lockstep and self._last_period >= 0 and i != self._last_period + 1 and not self._resumed
        if skipped or any(abs(v) >= _PLAUSIBLE for v in x):
            # In lockstep the plant reaches every boundary in turn, so a boundary state of a later
            # period, or one with absurd values, comes from another publisher: planning from it
            # would consume the period and ignore the plant's own state.
            self.diag.count("ignored_states")
            self.get_logger().warn(
                f"ignored a boundary state of period {i} (step {msg.step}) after period {self._last_period}: "
                f"out of sequence or implausible; is another node publishing on {topics.STATE}?",
                throttle_duration_sec=1.0,
            )
            return
        if not on_boundary:
            self.diag.count("late_periods")
        self._last_period = i
        self._resumed = False
        t0 = time.perf_counter()
        plan = self.planner.solve(np.array([msg.p, msg.v, msg.theta, msg.omega]))
        solve_s = time.perf_counter() - t0
        self._publish(msg, i, plan, solve_s)
        if not self._lockstep and solve_s > self.planner.settings.period_s:
            self.get_logger().warn(
                f"plan {i} took {solve_s * 1e3:.1f} ms, longer than the period", throttle_duration_sec=1.0
            )

    def _publish(self, state: SegwayState, i: int, plan, solve_s: float) -> None:  # noqa: ANN001
        out = PlannerReference()
        out.header.stamp = state.header.stamp
        out.header.frame_id = state.header.frame_id
        out.period = i
        out.step = state.step
        out.period_s = self.planner.settings.period_s
        out.z_reset = [float(v) for v in plan.z_reset]
        out.z_target = [float(v) for v in plan.z_target]
        out.u_m = float(plan.u_m)
        out.feasible = bool(plan.feasible)
        out.status = int(plan.status)
        out.reason = plan.reason
        out.cost = float(plan.cost)
        out.solve_time_s = solve_s
        out.horizon = self.planner.settings.horizon
        out.plan_z = plan.z.ravel().tolist()
        out.plan_v = plan.v.tolist()
        self._pub.publish(out)
        d = self.diag
        d.published[topics.REFERENCE] += 1
        d.count("plans")
        d.count({OPTIMAL: "optimal", SHIFTED: "shifted"}.get(plan.status, "infeasible"))
        d.counters["max_solve_ms"] = max(float(d.counters["max_solve_ms"]), round(solve_s * 1e3, 3))
        if plan.status != OPTIMAL:
            self._last_reason = f"period {i}: {plan.reason}"
            self.get_logger().warn(f"plan {i} not optimal: {plan.reason}", throttle_duration_sec=1.0)

    def _status(self) -> tuple[int, str]:
        if self.diag.counters.get("infeasible"):
            return diagnostics.WARN, self._last_reason
        return diagnostics.OK, f"{self.diag.counters['plans']} plans"

    def poll_active(self, now: float) -> float:
        """Open the start gate (then plan what came before it); the rest is driven by states."""
        wait = self.through_gate(self._gate, now, self._early, self._on_state)
        return math.inf if wait is None else wait

    def finish(self) -> None:
        """Final diagnostics, then wait until every subscriber acknowledged everything."""
        self.diag.finish(self._pub)


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_planner``: the planner alone in its process."""
    return container.run([PlannerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
