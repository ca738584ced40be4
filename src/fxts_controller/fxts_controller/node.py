"""fxts_controller: the fixed-time barrier QP answering every Segway state with a voltage.

A thin adapter around :class:`fxts_controller.controller.LowLevelController`, hosted by a
container (alone, or composed with the plant in one process); the lockstep protocol (wait for
the plan of period i on the boundary state of iT) is in docs/protocol.md.

Reference handling, each with its ``ControllerStatus.qp_status``:

* no reference yet (realtime start): ``u = 0`` sent, ``QP_NO_REFERENCE``;
* the reference of the current period (lockstep) or of the current or previous one (realtime):
  used as is, status from the QP;
* an older reference (the planner stalled): ``QP_STALE_REFERENCE``; the barrier QP keeps
  holding the Segway around the last target with ``u_m = 0`` (dropping a feed-forward planned
  for another period), which keeps the inverted pendulum upright where ``u = 0`` would not;
* a non-finite state: the core returns a safe finite command, ``QP_BAD_INPUT``;
* a non-finite or implausible (|entry| >= 1e6) reference, one not newer than the reference held, or
  one for a period beyond the next of the newest state, is rejected (counted, warned about) and
  never used;
* a state out of sequence is ignored (counted as ``ignored_states``, warned about) and never
  answered: in lockstep the next state must be step ``last + 1`` with a later stamp (and none is
  taken while a boundary state waits for its plan), so a duplicate, an old step, a jump ahead or
  a stamp going backwards from another publisher never makes the controller answer a step the
  plant did not publish; in realtime the step and the stamp must grow (after 100 states in a row
  that do not, the controller follows the stream again: a forged state far ahead cannot silence
  it). A second publisher on the state topic is named in the diagnostics status.

In realtime the controller answers only the newest of the states that arrived together (the
older ones are counted as ``superseded_states``): answering a backlog one by one only adds latency.

Every command is finite and within ``|u| <= u_max`` (the core guarantees it).

It is a managed node (:mod:`fxts_ros.managed`): ``configure`` validates the parameters and
builds the QP; ``activate`` opens its start gate and answers states; while not active it
publishes nothing at all (no command, no status: the plant then applies 0 V in realtime after
its ``command_hold_s``, and in lockstep waits for the command and ends the run after its
``command_timeout_s``); ``cleanup`` drops the QP and the references held.
"""

from __future__ import annotations

import math
import time
from collections import deque

from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand

from fxts_controller.controller import MODE_CODES, ControllerSettings, LowLevelController, preload
from fxts_controller.parameters import PARAMS, settings_from
from fxts_controller.status import BAD_INPUT, NAMES, NO_REFERENCE, STALE_REFERENCE
from fxts_ros import diagnostics, process, qos, topics
from fxts_ros.component import EARLY_MAX
from fxts_ros.gate import Readers, StartGate
from fxts_ros.host import Host
from fxts_ros.managed import ManagedComponent
from fxts_ros.protocol import PlanWait, StateSequence, boundary
from fxts_ros.samples import CommandSample, StateSample, StatusSample
from fxts_ros.timebase import NS_PER_S, ns_from_stamp, seconds_to_ns
from segway_sim.settings import PLAUSIBLE_ABS

_new = tuple.__new__
_STATUS_KEYS = {code: f"status_{name.lower()}" for code, name in NAMES.items()}


def _valid_reference(ref: PlannerReference) -> bool:
    values = (*ref.z_target, ref.u_m)
    return len(ref.z_target) == 4 and all(math.isfinite(v) and abs(v) < PLAUSIBLE_ABS for v in values)


class ControllerNode(ManagedComponent):
    """Answers each SegwayState with a VoltageCommand and a ControllerStatus."""

    loop_part = "update"

    def __init__(self, *, host: Host) -> None:
        preload()  # the compiled step before the lifecycle services exist: configure then waits for nothing
        super().__init__("fxts_controller", host=host)
        self.declare_table(PARAMS, settings_from, self._apply)  # type: ignore[arg-type]
        self._cmd_pub = self.stream_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
        self._status_pub = self.stream_publisher(ControllerStatus, topics.CONTROLLER_STATUS, qos.STREAM)
        # While inactive the newest plan and state are held and taken at activation: a lockstep
        # plant paused with it waits on exactly that state.
        self.stream_subscription(PlannerReference, topics.REFERENCE, self._on_reference, qos.REFERENCE,
                                 while_inactive="latest")
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, samples=True,
                                 while_inactive="latest")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.track(self._cmd_pub, self._status_pub)
        self.diag.counters.update({key: 0 for key in _STATUS_KEYS.values()})
        self.diag.counters.update(
            rejected_references=0, ignored_states=0, superseded_states=0, output_guard=0, max_solve_us=0.0
        )
        self.settings = ControllerSettings()
        self._mode_code = MODE_CODES[self.settings.mode]
        self._configure_from(self.parameter_values(), build=False)

    # -- lifecycle -------------------------------------------------------------------------
    def configure(self) -> None:
        """Validate the parameters together and build the QP; forget any earlier run."""
        self._configure_from(self.parameter_values(), build=True)

    def _configure_from(self, values: dict[str, object], *, build: bool) -> None:
        if build:
            self._apply(settings_from(values))
        self._lockstep = bool(values["lockstep"])
        self._ref_timeout_s = float(values["reference_timeout_s"])  # type: ignore[arg-type]
        want = [int(n) for n in values["expected_subscribers"]]  # type: ignore[attr-defined]
        self._start_timeout_s = float(values["start_timeout_s"])  # type: ignore[arg-type]
        self._gate = StartGate(self, [Readers(self._cmd_pub, want[0] if want else 0),
                                      Readers(self._status_pub, want[1] if len(want) > 1 else 0)],
                               timeout_s=self._start_timeout_s)
        self._early: deque[StateSample] = deque(maxlen=EARLY_MAX)  # before the gate opened: answered then
        self._ref: PlannerReference | None = None  # the newest valid reference
        self._sequence = StateSequence(lockstep=self._lockstep)
        self._plan_wait: PlanWait[StateSample] = PlanWait()  # lockstep: a boundary state waiting for its plan
        self._due: deque[StateSample] = deque()  # lockstep: states to answer, in order
        self._latest: StateSample | None = None  # realtime: newest state not answered yet
        self._plan: tuple[int, float, tuple[float, ...], tuple[float, ...], int] | None = None
        """Of the newest reference: ``(period, u_m, z_target, z_reset, stamp ns)`` as plain values."""
        self._max_solve_s = 0.0

    def activate(self) -> None:
        # A plan awaited before a deactivate gets its whole wait again.
        if self._plan_wait.state is not None:
            self._plan_wait.deadline = time.monotonic() + self._ref_timeout_s

    def cleanup(self) -> None:
        self._configure_from(self.parameter_values(), build=False)
        self.core = None  # type: ignore[assignment]  # rebuilt by the next configure

    def _apply(self, settings: ControllerSettings) -> None:
        self.settings = settings
        self.core = LowLevelController(settings)
        self._period_ns = seconds_to_ns(settings.fxt.period_s)
        self._mode_code = MODE_CODES[settings.mode]

    # -- inputs (they store; poll() answers) -----------------------------------------------
    def _on_reference(self, ref: PlannerReference) -> None:
        if not _valid_reference(ref):
            self.diag.count("rejected_references")
            self.get_logger().warn(
                f"rejected a non-finite or implausible reference (period {ref.period})", throttle_duration_sec=1.0
            )
            return
        newest = self._newest_period()
        if ref.period > newest + 1:
            # A plan for a period the plant has not reached (a foreign publisher, or a replayed
            # bag): holding it would make every genuine plan after it look old.
            self.diag.count("rejected_references")
            self.get_logger().warn(
                f"rejected reference of period {ref.period}: the newest state is in period {newest}",
                throttle_duration_sec=1.0,
            )
            return
        if self._ref is not None and ref.period <= self._ref.period:
            # The planner publishes one plan per period, in order: a second plan for the held
            # period, or an older one, comes from somewhere else.
            self.diag.count("rejected_references")
            self.get_logger().warn(
                f"rejected reference of period {ref.period}: not newer than the held {self._ref.period}",
                throttle_duration_sec=1.0,
            )
            return
        self._ref = ref
        # What every step needs of it, as plain floats once (not numpy scalars at 10 kHz).
        self._plan = (ref.period, float(ref.u_m), tuple(float(v) for v in ref.z_target),
                      tuple(float(v) for v in ref.z_reset), ns_from_stamp(ref.header.stamp))
        if self._plan_wait.met_by(ref.period):
            self._due.append(self._plan_wait.release())  # type: ignore[arg-type]

    def _period_of(self, t_ns: int) -> int:
        return boundary(t_ns, self._period_ns)[0]

    def _newest_period(self) -> int:
        """Period of the newest state taken in sequence (0 before any)."""
        last = self._sequence.last_t_ns
        return self._period_of(last) if last >= 0 else 0

    def _on_state(self, state: StateSample) -> None:
        if not self._gate.is_open:
            self._early.append(state)
            return
        t_ns = state.t_ns
        seq = self._sequence
        if not seq.accept(state.step, t_ns, waiting=self._plan_wait.state is not None):
            self.diag.count("ignored_states")
            self.get_logger().warn(
                f"ignored a state out of sequence (step {state.step}, stamp {t_ns} ns, after step "
                f"{seq.last_step}); is another node publishing on {topics.STATE}?",
                throttle_duration_sec=1.0,
            )
            return
        if seq.restarted:
            self.get_logger().warn(f"state sequence restarted at step {state.step}", throttle_duration_sec=1.0)
        if self._lockstep:
            i, on_boundary = boundary(t_ns, self._period_ns)
            if on_boundary and (self._ref is None or self._ref.period < i):
                # The first plan also carries the planner's start-up (imports, its start gate, the
                # first solve): it gets the start gate's timeout, as the plant's first command does.
                wait_s = self._ref_timeout_s if self._ref is not None else max(self._ref_timeout_s, self._start_timeout_s)
                self._plan_wait.hold(state, i, time.monotonic() + wait_s)
                return
            self._due.append(state)
            return
        # Realtime: answer only the newest state of what arrived together (poll() does it after
        # the batch); answering a backlog one by one would only add latency.
        if self._latest is not None:
            self.diag.count("superseded_states")
        self._latest = state

    # -- output ----------------------------------------------------------------------------
    def _answer(self, state: StateSample, *, waited_out: bool = False) -> None:
        t_ns = state.t_ns
        i = t_ns // self._period_ns
        if self._ref is None:
            self._publish(state, i, 0.0, 0.0, 0.0, math.nan, 0.0, NO_REFERENCE, 0.0, math.nan)
            return
        period, u_m, z, z_reset, plan_t_ns = self._plan
        p, v, th, om = x = (state.p, state.v, state.theta, state.omega)
        stale = waited_out or period < (i if self._lockstep else i - 1)
        if stale:
            u_m = 0.0
            res = self.core.step(x, z, u_m)
        else:
            # Seconds since the state the plan was made from (the reference's stamp); only the
            # moving-reference barrier uses it and the reset.
            res = self.core.step(x, z, u_m, z_reset, (t_ns - plan_t_ns) / NS_PER_S)
        status = STALE_REFERENCE if stale else res.status
        d0, d1, d2, d3 = p - z[0], v - z[1], th - z[2], om - z[3]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3)
        self._publish(state, period, res.u, res.u_l, res.u_m, res.h, res.slack, status, res.solve_time_s, dist)

    def _publish(
        self, state: StateSample, period: int, u: float, u_l: float, u_m: float, h: float,
        slack: float, status: int, solve_s: float, dist: float,
    ) -> None:
        u_max = self.settings.u_max
        if not (math.isfinite(u) and -u_max <= u <= u_max):
            # The core guarantees this never happens; the node checks anyway, so that no
            # non-finite or out-of-bounds voltage can ever leave it.
            self.diag.count("output_guard")
            u = min(u_max, max(-u_max, u)) if math.isfinite(u) else 0.0
            status = BAD_INPUT
        u_m = float(u_m) if math.isfinite(u_m) else 0.0
        t_ns, step, frame = state.t_ns, state.step, state.frame_id
        # Stamped with the state's time: the command answers that state.
        self._cmd_pub.publish_sample(_new(CommandSample, (t_ns, step, float(u), float(u_l), u_m, frame)))
        self._status_pub.publish_sample(_new(StatusSample, (
            t_ns, step, period, self._mode_code, float(h), float(dist), float(slack), float(u_l), u_m, float(u),
            status, float(solve_s), frame)))
        counters = self.diag.counters
        key = _STATUS_KEYS[status]
        counters[key] += 1  # type: ignore[operator]
        if solve_s > self._max_solve_s:
            self._max_solve_s = solve_s
            counters["max_solve_us"] = round(solve_s * 1e6, 1)

    def _status(self) -> tuple[int, str]:
        c = self.diag.counters
        problems = [f"{k} {c[k]}" for k in ("status_bad_input", "status_stale_reference", "rejected_references",
                                            "ignored_states", "output_guard") if c[k]]
        publishers = self.count_publishers(topics.STATE)
        if publishers > 1:
            problems.append(f"{publishers} publishers on {topics.STATE} (only segway_sim expected)")
        if problems:
            return diagnostics.WARN, "; ".join(problems)
        return diagnostics.OK, f"mode {self.settings.mode}"

    # -- work (driven by the host) ---------------------------------------------------------
    def poll_active(self, now: float) -> float:
        """Open the start gate; answer the states due (lockstep) or the newest (realtime); time
        out a missing plan."""
        wait = self.through_gate(self._gate, now, self._early, self._on_state)
        if wait is not None:
            return wait
        due = self._due
        while due:
            self._answer(due.popleft())
        latest = self._latest
        if latest is not None:
            self._latest = None
            self._answer(latest)
        plan_wait = self._plan_wait
        if plan_wait.state is None:
            return math.inf
        if not plan_wait.overdue(now):
            return plan_wait.deadline
        pending = plan_wait.release()
        self.get_logger().error(
            f"no plan for period {plan_wait.period} in time: answering with "
            + ("the stale reference" if self._ref is not None else "u = 0 (no plan yet)")
        )
        self._answer(pending, waited_out=True)  # type: ignore[arg-type]
        return math.inf

    def finish(self) -> None:
        """Final diagnostics, then wait until every subscriber acknowledged everything."""
        self.diag.finish(self._cmd_pub, self._status_pub)


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_controller``: the controller alone in its process."""
    return process.run([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
