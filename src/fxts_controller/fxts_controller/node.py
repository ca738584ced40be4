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
from collections import deque
import time

from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand

from fxts_controller.controller import ControllerSettings, LowLevelController, preload
from fxts_controller.parameters import PARAMS, settings_from
from fxts_controller.status import BAD_INPUT, NAMES, NO_REFERENCE, STALE_REFERENCE
from fxts_ros import container, diagnostics, qos, topics
from fxts_ros.component import EARLY_MAX
from fxts_ros.container import Container
from fxts_ros.gate import Readers, StartGate
from fxts_ros.managed import ManagedComponent
from fxts_ros.timebase import NS_PER_S, ns_from_stamp, period_index, seconds_to_ns

MODE_CODES = {"fxt": ControllerStatus.MODE_FXT, "exponential": ControllerStatus.MODE_EXPONENTIAL,
              "off": ControllerStatus.MODE_OFF}


_PLAUSIBLE = 1e6  # |entries| above this are treated as garbage, not as a plan
_RESYNC_AFTER = 100  # realtime: consecutive states behind the held one before following them


def _valid_reference(ref: PlannerReference) -> bool:
    values = (*ref.z_target, ref.u_m)
    return len(ref.z_target) == 4 and all(math.isfinite(v) and abs(v) < _PLAUSIBLE for v in values)


class ControllerNode(ManagedComponent):
    """Answers each SegwayState with a VoltageCommand and a ControllerStatus."""

    def __init__(self, *, host: Container) -> None:
        preload()  # the compiled step before the lifecycle services exist: configure then waits for nothing
        super().__init__("fxts_controller", host=host)
        self.declare_table(PARAMS, settings_from, self._apply)  # type: ignore[arg-type]
        self._cmd_pub = self.stream_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
        self._status_pub = self.stream_publisher(ControllerStatus, topics.CONTROLLER_STATUS, qos.STREAM)
        # While inactive the newest plan and state are held and taken at activation: a lockstep
        # plant paused with it waits on exactly that state.
        self.stream_subscription(PlannerReference, topics.REFERENCE, self._on_reference, qos.REFERENCE,
                                 while_inactive="latest")
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, while_inactive="latest")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.published.update({topics.VOLTAGE: 0, topics.CONTROLLER_STATUS: 0})
        self.diag.counters.update({f"status_{name.lower()}": 0 for name in NAMES.values()})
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
        self._early: deque[SegwayState] = deque(maxlen=EARLY_MAX)  # before the gate opened: answered then
        self._ref: PlannerReference | None = None  # the newest valid reference
        self._pending: SegwayState | None = None  # lockstep: boundary state waiting for its plan
        self._pending_deadline = 0.0
        self._latest: SegwayState | None = None  # realtime: newest state not answered yet
        self._out_of_sequence_run = 0
        self._last_step = -1  # the newest state taken in sequence (-1: none yet)
        self._last_t_ns = -1

    def activate(self) -> None:
        # A plan awaited before a deactivate gets its whole wait again.
        if self._pending is not None:
            self._pending_deadline = time.monotonic() + self._ref_timeout_s

    def cleanup(self) -> None:
        self._configure_from(self.parameter_values(), build=False)
        self.core = None  # type: ignore[assignment]  # rebuilt by the next configure

    def _apply(self, settings: ControllerSettings) -> None:
        self.settings = settings
        self.core = LowLevelController(settings)
        self._period_ns = seconds_to_ns(settings.fxt.period_s)
        self._mode_code = MODE_CODES[settings.mode]

    # -- inputs ----------------------------------------------------------------------------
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
        pending = self._pending
        if pending is not None and ref.period >= self._period_of(pending):
            self._pending = None
            self._answer(pending)

    def _period_of(self, state: SegwayState) -> int:
        return period_index(ns_from_stamp(state.header.stamp), self._period_ns)[0]

    def _newest_period(self) -> int:
        """Period of the newest state taken in sequence (0 before any)."""
        return period_index(self._last_t_ns, self._period_ns)[0] if self._last_t_ns >= 0 else 0

    def _in_sequence(self, step: int, t_ns: int) -> bool:
        if self._last_step < 0:
            return True
        if self._lockstep:
            return self._pending is None and step == self._last_step + 1 and t_ns > self._last_t_ns
        if step > self._last_step and t_ns > self._last_t_ns:
            self._out_of_sequence_run = 0
            return True
        # Realtime: a state that does not move forward is ignored, unless the stream keeps going
        # "backwards" for a while: then the held position was the outlier (a forged state far
        # ahead, or the plant restarted), and the controller follows the stream again.
        self._out_of_sequence_run += 1
        if self._out_of_sequence_run > _RESYNC_AFTER:
            self._out_of_sequence_run = 0
            self.get_logger().warn(f"state sequence restarted at step {step}", throttle_duration_sec=1.0)
            return True
        return False

    def _on_state(self, state: SegwayState) -> None:
        if not self._gate.is_open:
            self._early.append(state)
            return
        t_ns = ns_from_stamp(state.header.stamp)
        if not self._in_sequence(state.step, t_ns):
            self.diag.count("ignored_states")
            self.get_logger().warn(
                f"ignored a state out of sequence (step {state.step}, stamp {t_ns} ns, after step "
                f"{self._last_step}); is another node publishing on {topics.STATE}?",
                throttle_duration_sec=1.0,
            )
            return
        self._last_step, self._last_t_ns = state.step, t_ns
        if self._lockstep:
            i, on_boundary = period_index(t_ns, self._period_ns)
            if on_boundary and (self._ref is None or self._ref.period < i):
                self._pending = state
                # The first plan also carries the planner's start-up (imports, its start gate, the
                # first solve): it gets the start gate's timeout, as the plant's first command does.
                wait_s = self._ref_timeout_s if self._ref is not None else max(self._ref_timeout_s, self._start_timeout_s)
                self._pending_deadline = time.monotonic() + wait_s
                return
            self._answer(state)
            return
        # Realtime: answer only the newest state of what arrived together (poll() does it after
        # the batch); answering a backlog one by one would only add latency.
        if self._latest is not None:
            self.diag.count("superseded_states")
        self._latest = state

    # -- output ----------------------------------------------------------------------------
    def _answer(self, state: SegwayState, *, waited_out: bool = False) -> None:
        i = self._period_of(state)
        ref = self._ref
        x = (state.p, state.v, state.theta, state.omega)
        if ref is None:
            self._publish(state, i, 0.0, 0.0, 0.0, math.nan, 0.0, NO_REFERENCE, 0.0, math.nan)
            return
        stale = waited_out or ref.period < (i if self._lockstep else i - 1)
        u_m = 0.0 if stale else ref.u_m
        z = ref.z_target
        if stale:
            res = self.core.step(x, z, u_m)
        else:
            # Seconds since the state the plan was made from (the reference's stamp); only the
            # moving-reference barrier uses it and the reset.
            t_s = (ns_from_stamp(state.header.stamp) - ns_from_stamp(ref.header.stamp)) / NS_PER_S
            res = self.core.step(x, z, u_m, ref.z_reset, t_s)
        status = STALE_REFERENCE if stale else res.status
        dist = math.sqrt(sum((a - b) ** 2 for a, b in zip(x, z)))
        self._publish(state, ref.period, res.u, res.u_l, res.u_m, res.h, res.slack, status, res.solve_time_s, dist)

    def _publish(
        self, state: SegwayState, period: int, u: float, u_l: float, u_m: float, h: float,
        slack: float, status: int, solve_s: float, dist: float,
    ) -> None:
        u_max = self.settings.u_max
        if not (math.isfinite(u) and -u_max <= u <= u_max):
            # The core guarantees this never happens; the node checks anyway, so that no
            # non-finite or out-of-bounds voltage can ever leave it.
            self.diag.count("output_guard")
            u = min(u_max, max(-u_max, u)) if math.isfinite(u) else 0.0
            status = BAD_INPUT
        # Fresh messages: ownership passes to the subscribers in this process (the header is the
        # state's own, which nobody modifies either). Every value is a float or int computed
        # here, so rosidl's per-field checks are skipped.
        u_m = float(u_m) if math.isfinite(u_m) else 0.0
        header, step = state.header, state.step
        self._cmd_pub.publish(VoltageCommand(header=header, step=step, u=float(u), u_l=float(u_l), u_m=u_m,
                                             check_fields=False))
        self._status_pub.publish(ControllerStatus(
            header=header, step=step, period=period, mode=self._mode_code, h=float(h), dist_to_target=float(dist),
            slack=float(slack), u_l=float(u_l), u_m=u_m, u=float(u), qp_status=status, solve_time_s=float(solve_s),
            check_fields=False))
        d = self.diag
        d.published[topics.VOLTAGE] += 1
        d.published[topics.CONTROLLER_STATUS] += 1
        key = f"status_{NAMES[status].lower()}"
        d.counters[key] = int(d.counters[key]) + 1
        if solve_s * 1e6 > float(d.counters["max_solve_us"]):
            d.counters["max_solve_us"] = round(solve_s * 1e6, 1)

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

    # -- work (driven by the container) -----------------------------------------------------
    def poll_active(self, now: float) -> float:
        """Open the start gate; answer the newest state (realtime); time out a missing plan."""
        wait = self.through_gate(self._gate, now, self._early, self._on_state)
        if wait is not None:
            return wait
        latest = self._latest
        if latest is not None:
            self._latest = None
            self._answer(latest)
        pending = self._pending
        if pending is None:
            return math.inf
        if now <= self._pending_deadline:
            return self._pending_deadline
        self._pending = None
        self.get_logger().error(
            f"no plan for period {self._period_of(pending)} in time: answering with "
            + ("the stale reference" if self._ref is not None else "u = 0 (no plan yet)")
        )
        self._answer(pending, waited_out=True)
        return math.inf

    def finish(self) -> None:
        """Final diagnostics, then wait until every subscriber acknowledged everything."""
        self.diag.finish(self._cmd_pub, self._status_pub)


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_controller``: the controller alone in its process."""
    return container.run([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
