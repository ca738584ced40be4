"""fxts_planner: the paper's MPC solved at every period boundary of simulated time.

A thin adapter around :class:`fxts_planner.mpc.MpcPlanner`, hosted by a container: it takes the
plant's state at each planning instant (``segway/boundary_state``), solves, and publishes the plan
as a ``PlannerReference`` (docs/protocol.md). In lockstep the solve is instantaneous in simulated
time (the graph waits for it); in realtime it runs in a process of its own
(:mod:`fxts_planner.plan_worker`), beside the 10 kHz loop.

It is a managed node (:mod:`fxts_ros.managed`): ``configure`` validates the parameters and builds
the MPC (milliseconds: the problem is parametrised once); ``activate`` opens its start gate and
plans; while not active it publishes nothing (the controller then holds its last reference, as
when the planner stalls: ``QP_STALE_REFERENCE``); ``cleanup`` drops the MPC and the periods seen.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from fxts_msgs.msg import PlannerReference, SegwayState

from fxts_planner.mpc import MpcPlanner, MpcSettings, Plan
from fxts_planner.parameters import PARAMS, settings_from
from fxts_planner.plan_worker import PlanWorker, WorkerError
from fxts_planner.status import OPTIMAL, SHIFTED
from fxts_ros import diagnostics, process, qos, topics
from fxts_ros.component import EARLY_MAX
from fxts_ros.gate import Readers, StartGate
from fxts_ros.host import Host
from fxts_ros.managed import ManagedComponent
from fxts_ros.protocol import boundary
from fxts_ros.samples import StateSample
from fxts_ros.timebase import seconds_to_ns, stamp_from_ns
from segway_sim.model import linearization
from segway_sim.settings import PLAUSIBLE_ABS


class PlannerNode(ManagedComponent):
    """Solves the MPC on period-boundary states and publishes PlannerReference."""

    loop_part = "boundary"

    def __init__(self, *, host: Host) -> None:
        super().__init__("fxts_planner", host=host)
        self.declare_table(PARAMS, settings_from, self._build)  # type: ignore[arg-type]
        self._pub = self.stream_publisher(PlannerReference, topics.REFERENCE, qos.REFERENCE, keep_history=True)
        # The plant's state at each planning instant (remapped to a full-rate state stream, the
        # planner takes the boundary states of it). While inactive the newest is held and taken at
        # activation (the boundary state a lockstep plant waits on while the planner is paused).
        self.stream_subscription(SegwayState, topics.BOUNDARY_STATE, self._on_state, qos.REFERENCE, samples=True,
                                 while_inactive="latest")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.track(self._pub)
        self.diag.counters.update(
            plans=0, optimal=0, shifted=0, infeasible=0, max_solve_ms=0.0, late_periods=0, ignored_states=0,
            max_latency_ms=0.0, states_in=0,
        )
        self.planner: MpcPlanner | None = None
        self._worker: PlanWorker | None = None
        self._period_ns = seconds_to_ns(MpcSettings().period_s)
        self._last_reason = ""
        self._configure_from(self.parameter_values())

    # -- lifecycle -------------------------------------------------------------------------
    def configure(self) -> None:
        """Validate the parameters together and build the MPC (in realtime, in a process of its
        own: :mod:`fxts_planner.plan_worker`); forget any earlier run."""
        values = self.parameter_values()
        self._build(settings_from(values))
        self._configure_from(values)
        self._close_worker()
        if not self._lockstep:
            a, b = linearization()
            try:
                self._worker = PlanWorker(self.planner.settings, a, b)  # type: ignore[union-attr]
            except WorkerError as exc:
                raise ValueError(str(exc)) from None

    def _configure_from(self, values: dict[str, object]) -> None:
        self._lockstep = bool(values["lockstep"])
        self._expected = int(values["expected_subscribers"])  # type: ignore[call-overload]
        self._start_timeout_s = float(values["start_timeout_s"])  # type: ignore[arg-type]
        self._gate = StartGate(self, [Readers(self._pub, self._expected)], timeout_s=self._start_timeout_s)
        self._early: deque[StateSample] = deque(maxlen=EARLY_MAX)  # before the gate opened: planned then
        self._due: deque[tuple[StateSample, int]] = deque()  # boundary states to plan from, with their period
        self._solving: tuple[StateSample, int, float] | None = None  # realtime: at the worker, since when
        self._last_period = -1
        self._resumed = False  # activated again: the next boundary is planned even if periods were missed

    def activate(self) -> None:
        self._resumed = self._last_period >= 0

    def cleanup(self) -> None:
        self._configure_from(self.parameter_values())
        self._close_worker()
        self.planner = None

    def _close_worker(self) -> None:
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def _build(self, settings: MpcSettings) -> None:
        a, b = linearization()
        self.planner = MpcPlanner(settings, a, b)
        self._period_ns = seconds_to_ns(settings.period_s)
        self.planner.reset()

    # -- input (it stores; poll() plans) ----------------------------------------------------
    def _on_state(self, state: StateSample) -> None:
        self.diag.counters["states_in"] += 1  # type: ignore[operator]
        self._take_state(state)

    def _take_state(self, state: StateSample) -> None:
        # Only the boundary states matter (all of them on segway/boundary_state; one in T/dt of a
        # full-rate stream remapped onto it). A state held until the start gate opened comes here
        # again then (counted once, on arrival).
        i, on_boundary = boundary(state.t_ns, self._period_ns)
        if i <= self._last_period or (self._lockstep and not on_boundary):
            return
        if not self._gate.is_open:
            self._early.append(state)
            return
        x = (state.p, state.v, state.theta, state.omega)
        skipped = self._lockstep and self._last_period >= 0 and i != self._last_period + 1 and not self._resumed
        if skipped or any(abs(v) >= PLAUSIBLE_ABS for v in x):
            # In lockstep the plant reaches every boundary in turn, so a boundary state of a later
            # period, or one with absurd values, comes from another publisher: planning from it
            # would consume the period and ignore the plant's own state.
            self.diag.count("ignored_states")
            self.get_logger().warn(
                f"ignored a boundary state of period {i} (step {state.step}) after period {self._last_period}: "
                f"out of sequence or implausible; is another node publishing on {topics.BOUNDARY_STATE}?",
                throttle_duration_sec=1.0,
            )
            return
        if not on_boundary:
            self.diag.count("late_periods")
        self._last_period = i
        self._resumed = False
        self._due.append((state, i))

    # -- work (driven by the host) ---------------------------------------------------------
    def poll_active(self, now: float) -> float:
        """Open the start gate (then plan what came before it); plan the boundary states that came
        (lockstep: here and now; realtime: at the worker, publishing each plan when it is done)."""
        wait = self.through_gate(self._gate, now, self._early, self._take_state)
        if wait is not None:
            return wait
        if self._worker is None:
            while self._due:
                state, i = self._due.popleft()
                t0 = time.perf_counter()
                plan = self.planner.solve(np.array([state.p, state.v, state.theta, state.omega]))  # type: ignore[union-attr]
                self._publish(state, i, plan, time.perf_counter() - t0)
            return math.inf
        return self._poll_worker(now)

    def _poll_worker(self, now: float) -> float:
        worker = self._worker
        assert worker is not None
        if self._solving is not None:
            plan = worker.take()
            if plan is None:
                return now + 1e-4  # looked at again with the next step
            state, i, since = self._solving
            self._solving = None
            latency_s = time.monotonic() - since
            self._publish(state, i, plan, plan.solve_time_s)
            d = self.diag.counters
            d["max_latency_ms"] = max(float(d["max_latency_ms"]), round(latency_s * 1e3, 3))
            if latency_s > self.planner.settings.period_s:  # type: ignore[union-attr]
                self.get_logger().warn(f"plan {i} took {latency_s * 1e3:.1f} ms, longer than the period",
                                       throttle_duration_sec=1.0)
        if self._due and self._solving is None:
            # The newest boundary state: an older one still waiting lost its period already.
            state, i = self._due.pop()
            self._due.clear()
            worker.submit((state.p, state.v, state.theta, state.omega))
            self._solving = (state, i, now)
            return now + 1e-4
        return math.inf

    def _publish(self, state: StateSample, i: int, plan: Plan, solve_s: float) -> None:
        out = PlannerReference()
        out.header.stamp = stamp_from_ns(state.t_ns)
        out.header.frame_id = state.frame_id
        out.period = i
        out.step = state.step
        out.period_s = self.planner.settings.period_s  # type: ignore[union-attr]
        out.z_reset = [float(v) for v in plan.z_reset]
        out.z_target = [float(v) for v in plan.z_target]
        out.u_m = float(plan.u_m)
        out.feasible = bool(plan.feasible)
        out.status = int(plan.status)
        out.reason = plan.reason
        out.cost = float(plan.cost)
        out.solve_time_s = solve_s
        out.horizon = self.planner.settings.horizon  # type: ignore[union-attr]
        out.plan_z = plan.z.ravel().tolist()
        out.plan_v = plan.v.tolist()
        self._pub.publish(out)
        d = self.diag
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

    def finish(self) -> None:
        """Final diagnostics, then wait until every subscriber acknowledged everything."""
        self.diag.finish(self._pub)
        self._close_worker()


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_planner``: the planner alone in its process."""
    return process.run([PlannerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
