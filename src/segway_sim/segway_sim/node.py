"""segway_sim: the nonlinear Segway integrated at a fixed step and published as a ROS 2 node.

The node only moves numbers between its streams and :mod:`segway_sim.integrator`; the pacing
(lockstep or realtime) is described in docs/protocol.md and its rules live in
:mod:`fxts_ros.protocol`. It is a component: whatever hosts it calls :meth:`SegwaySimNode.poll`,
where it steps (its write: the held command over one ``dt``; then its read: state k out); in the
process that hosts it, the step loop (:mod:`fxts_ros.step_loop`) does so in the graph's order.

It is a managed node (:mod:`fxts_ros.managed`): ``configure`` validates the parameters and sets
the state to ``x0``; ``activate`` opens the start gate and steps; ``deactivate`` stops stepping
and publishing, holding the state (``activate`` resumes from it, the realtime clock re-anchored
so that no steps are made up); ``cleanup`` forgets the run (the next configure starts at ``x0``).
Without commands it never applies a stale or unbounded voltage: every command is saturated to
``u_max``; in lockstep it waits ``command_timeout_s`` for the command of each step and then ends
the run as failed; in realtime a command is applied for at most ``command_hold_s``, then 0 V
until a new one arrives (counted as ``stale_steps``). What the plant integrates is
:class:`segway_sim.plant.Plant`, shared with the single-process loop: with the realism parameters
(an input delay, model mismatch, a disturbance; all off by default) it is not the controller's model.
Its services (``~/pause``, ``~/resume``, ``~/reset``, ``~/reposition``) control the simulation between two
steps: paused it takes no step; a reset or reposition replaces the next state (time goes on) and is
published on ``segway/reposition`` (docs/interfaces.md).

Realtime accounting, as a control engineer counts it: a step is *missed* when it is taken after
its period has ended (the plant ran more than ``dt`` behind the wall clock), and a command is
missed when the step after its state went ahead without it (the plant applied an older one).
``lag_s`` (at the end), ``max_lag_s``, ``missed_steps`` and ``missed_commands`` are in the
diagnostics.
"""

from __future__ import annotations

import math
import time
from typing import Any

from fxts_msgs.msg import SegwayState, VoltageCommand
from fxts_msgs.srv import Reposition
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from fxts_ros import diagnostics, process, qos, topics
from fxts_ros.gate import Readers, StartGate
from fxts_ros.host import Host
from fxts_ros.managed import ManagedComponent
from fxts_ros.protocol import CommandWait
from fxts_ros.samples import FRAME_ID, ClockSample, CommandSample, StateSample
from segway_sim.parameters import PARAMS
from segway_sim.plant import Plant
from segway_sim.settings import PLAUSIBLE_ABS, PlantSettings

_new = tuple.__new__


class SegwaySimNode(ManagedComponent):
    """Publishes SegwayState and /clock every step; applies VoltageCommand (saturated)."""

    ends_run = True
    loop_part = "plant"

    def __init__(self, *, host: Host) -> None:
        super().__init__("segway_sim", host=host)
        self.declare_table(PARAMS, PlantSettings.from_mapping, self._apply_settings)
        self._apply_settings(PlantSettings())
        self._state_pub = self.stream_publisher(SegwayState, topics.STATE, qos.STREAM)
        self._clock_pub = self.stream_publisher(Clock, topics.CLOCK, qos.STREAM)
        self._boundary_pub = self.stream_publisher(SegwayState, topics.BOUNDARY_STATE, qos.REFERENCE)
        self._reposition_pub = self.stream_publisher(SegwayState, topics.REPOSITION, qos.REFERENCE)
        # A command that comes while the plant is inactive is kept (never applied until it is active
        # again): in lockstep it answers the state the plant holds.
        self.stream_subscription(VoltageCommand, topics.VOLTAGE, self._on_command, qos.STREAM_SUB_LATE,
                                 samples=True, while_inactive="keep")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.track(self._state_pub, self._clock_pub, self._boundary_pub)  # segway/reposition: once it is used
        self.diag.counters.update(
            steps=0, rejected_nonfinite=0, rejected_wrong_step=0, saturated=0, stale_steps=0, lag_s=0.0,
            max_lag_s=0.0, missed_steps=0, missed_commands=0, finished=0, paused=0, repositions=0,
            reposition_steps="",
        )
        self._last_error = ""
        # Simulation control (docs/interfaces.md): answered by the host's loop between two steps.
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Reposition, "~/reposition", self._on_reposition)
        self._reset()

    # -- lifecycle -------------------------------------------------------------------------
    def configure(self) -> None:
        """Validate the parameters together; the state starts at ``x0``."""
        self._apply_settings(PlantSettings.from_mapping(self.parameter_values()))
        self._reset()

    def activate(self) -> None:
        self._resumed = self._started

    def cleanup(self) -> None:
        self._reset()

    def _reset(self) -> None:
        s = self.settings
        self._gate = StartGate(self, [Readers(self._state_pub, s.expected_subscribers, s.expected_readers),
                                      Readers(self._boundary_pub, 0, s.expected_boundary_readers)],
                               timeout_s=s.start_timeout_s)
        self._started = False
        self._resumed = False  # activated again after a deactivate: re-anchor the clocks
        self._paused = False  # the pause service: no step until resume
        self._move_to: tuple[float, float, float, float] | None = None  # the next state (reset, reposition)
        self._moved = False  # the state just published is a reposition's: announce it
        self._reposition_steps: list[int] = []
        self.diag.counters.update(paused=0, repositions=0, reposition_steps="")
        self._plant = Plant(s)
        self._x = self._plant.x
        self._k = 0
        self._u_applied = 0.0
        self._wait = CommandWait()  # lockstep: the command of the step published last
        self._latest_u = 0.0  # realtime: latest valid command, held for command_hold_s
        self._latest_step = -1  # realtime: the state it answered
        self._latest_at = -math.inf  # realtime: when it came, on the plant's schedule
        self._next_boundary_ns = 0  # the first state at or after it goes out as a boundary state
        self._lag_s = 0.0
        self._t_first = time.monotonic()  # wall time of state 0, for the achieved rate
        self._t_last = self._t_first  # and of the last step
        self.diag.counters["steps"] = 0

    # -- parameters ------------------------------------------------------------------------
    def _apply_settings(self, settings: object) -> None:
        assert isinstance(settings, PlantSettings)
        self.settings = settings
        self._lockstep = settings.mode == "lockstep"
        self._dt_ns = settings.dt_ns
        self._period_ns = settings.period_ns
        self._last_step = settings.steps  # a property that divides: once, not every step
        plant = getattr(self, "_plant", None)
        if plant is not None:  # u_max changes live; everything else waits for the next configure
            plant.u_max = settings.u_max

    # -- messages --------------------------------------------------------------------------
    def _publish_state(self) -> None:
        t_ns = self._k * self._dt_ns
        p, v, theta, omega = self._x
        state = _new(StateSample, (t_ns, self._k, p, v, theta, omega, self._u_applied, self._lockstep, FRAME_ID))
        self._state_pub.publish_sample(state)
        self._clock_pub.publish_sample(_new(ClockSample, (t_ns,)))
        period_ns = self._period_ns
        if period_ns and t_ns >= self._next_boundary_ns:  # the first state at or after i T
            self._next_boundary_ns = (t_ns // period_ns + 1) * period_ns
            self._boundary_pub.publish_sample(state)
        if self._moved:
            self._moved = False
            self._reposition_pub.publish_sample(state)

    def _on_command(self, cmd: CommandSample) -> None:
        u = cmd.u
        if not math.isfinite(u):
            self.diag.count("rejected_nonfinite")
            self.get_logger().warn(f"rejected a non-finite command (step {cmd.step})", throttle_duration_sec=1.0)
            return
        if self._lockstep:
            if not self._wait.offer(cmd.step, u):
                self.diag.count("rejected_wrong_step")
                self.get_logger().warn(
                    f"rejected a command for step {cmd.step} while waiting for step {self._wait.awaiting}",
                    throttle_duration_sec=1.0,
                )
        else:
            self._latest_u = u
            self._latest_step = cmd.step
            # On the plant's own schedule (the time step k is due), so that the hold is
            # command_hold_s of simulated time even while a plant that fell behind catches up
            # (in wall time it spanned more steps then: 54 for 50 at a load of 7).
            self._latest_at = min(time.monotonic(), self._t_first + self._k * self.settings.dt)

    def _advance(self, u: float) -> None:
        plant = self._plant
        self._x = plant.step(u)  # the input delay, the saturation and the true model (segway_sim.plant)
        self._u_applied = plant.u_applied
        if plant.saturated:
            self.diag.count("saturated")
        self._k += 1
        self.diag.counters["steps"] = self._k
        self._t_last = time.monotonic()
        if self._move_to is not None:
            self._moved_to(self._move_to)

    # -- simulation control (services) -----------------------------------------------------
    def _moved_to(self, x: tuple[float, float, float, float]) -> None:
        """State k (about to be published) is ``x``, not the step's result."""
        self._move_to = None
        self._plant.reposition(x)
        self._x = self._plant.x
        self._moved = True
        if not self._reposition_steps and self._reposition_pub.count == 0:
            # Counted from the first move on: a run without one publishes no segway/reposition.
            self.diag.track(self._reposition_pub)
        self._reposition_steps.append(self._k)
        counters = self.diag.counters
        counters["repositions"] = len(self._reposition_steps)
        counters["reposition_steps"] = " ".join(str(k) for k in self._reposition_steps)
        self.get_logger().info(f"repositioned: state {self._k} is {list(self._x)}")

    def _control_refused(self) -> str | None:
        if not self.is_active:
            return f"segway_sim is {self.lifecycle_state()}, not active"
        if self.done:
            return "the run has ended"
        return None

    def _on_pause(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        refused = self._control_refused() or ("already paused" if self._paused else None)
        response.success, response.message = refused is None, refused or f"paused after state {self._k}"
        if refused is None:
            self._paused = True
            self.diag.counters["paused"] = 1
        return response

    def _on_resume(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        refused = self._control_refused() or (None if self._paused else "not paused")
        response.success, response.message = refused is None, refused or f"resumed at state {self._k}"
        if refused is None:
            self._paused = False
            self._resumed = self._started  # the time spent paused is nobody's: re-anchor the clocks
            self.diag.counters["paused"] = 0
        return response

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._move(tuple(self.settings.x0), response)  # type: ignore[arg-type]

    def _on_reposition(self, request: Reposition.Request, response: Reposition.Response) -> Reposition.Response:
        x = tuple(float(v) for v in request.x)
        if not all(math.isfinite(v) and abs(v) < PLAUSIBLE_ABS for v in x):
            response.success = False
            response.message = f"x must be 4 finite numbers below {PLAUSIBLE_ABS:g} in magnitude (got {list(x)})"
            return response
        return self._move(x, response)  # type: ignore[arg-type]

    def _move(self, x: tuple[float, float, float, float], response: Any) -> Any:
        refused = self._control_refused() or (None if self._started else "the run has not started: set x0")
        response.success = refused is None
        if refused is None:
            self._move_to = x
            response.message = f"state {self._k + 1} will be {list(x)}"
        else:
            response.message = refused
        return response

    # -- work (driven by the host) ---------------------------------------------------------
    def steps_made(self) -> int:
        """States published so far (the step loop times the work of each)."""
        return self._k + self._started

    def next_poll(self) -> float:
        """When the next step can be taken (0: now; the step loop's question, which waits on DDS and
        the services until then). Not active, or paused: never by itself (a lifecycle transition, a
        resume, comes as a service request); active but not started: when the start gate looks at its
        readers again. (Answering 0 here made the loop of a plant waiting for its manager or its
        readers spin a whole core: the other processes of a run starting on a 2-core machine lost it.)"""
        if self.done or not self.is_active or self._paused:
            return math.inf
        if self._resumed:
            return 0.0
        if not self._started:
            return self._gate.next_check
        if self._lockstep:
            return 0.0 if self._wait.command is not None else self._wait.deadline
        return self._t_first + (self._k + 1) * self.settings.dt

    def poll_active(self, now: float) -> float:
        """Open the start gate, then step: on each command (lockstep) or on the wall clock."""
        if self._paused:
            return math.inf
        if self._resumed:
            self._resume(now)
        if not self._started:
            if not self._gate.is_open:
                failed = self._gate.check(now)
                if failed is not None:
                    self._fail(failed)
                return self._gate.next_check
            self._start(now)
        if self._lockstep:
            return self._step_lockstep(now)
        return self._step_realtime(now)

    def _start(self, now: float) -> None:
        self._started = True
        self._t_first = now
        self._publish_state()
        # The first command also waits for the controller's own start gate (its readers
        # matching, docs/protocol.md): the graph is still connecting.
        s = self.settings
        self._wait.expect(self._k, now, max(s.command_timeout_s, s.start_timeout_s))

    def _resume(self, now: float) -> None:
        """Activated again: the time spent inactive is not the controller's, nor due steps."""
        self._resumed = False
        self._wait.resume(now)
        self._t_first = now - self._k * self.settings.dt

    def _step_lockstep(self, now: float) -> float:
        wait = self._wait
        u = wait.command
        if u is None:
            if now > wait.deadline:
                self._fail(f"no valid command for step {self._k} within {wait.wait_s} s "
                           f"(is fxts_controller running on this domain?)")
            return wait.deadline
        if self._at_the_end():
            # The last state is answered too (its command is checked, never applied): the run
            # ends only when the controller, and on a boundary the planner, have acted on it,
            # so the final plan and command are in every recording, not only in a won race.
            return math.inf
        self._advance(u)
        self._publish_state()
        wait.expect(self._k, now, self.settings.command_timeout_s)
        return 0.0 if wait.command is not None else wait.deadline

    def _step_realtime(self, now: float) -> float:
        if self._at_the_end():
            return math.inf
        dt = self.settings.dt
        due = self._t_first + (self._k + 1) * dt
        if now < due:
            return due
        u = self._latest_u
        if due - self._latest_at > self.settings.command_hold_s + 1e-9 and self._latest_at > -math.inf:
            u = 0.0  # the controller went quiet: no stale voltage
            self.diag.count("stale_steps")
        counters = self.diag.counters
        if self._latest_step != self._k and self._k > 0:
            counters["missed_commands"] = int(counters["missed_commands"]) + 1
        lag = now - due
        if lag >= dt:
            counters["missed_steps"] = int(counters["missed_steps"]) + 1
        self._advance(u)
        self._publish_state()
        self._lag_s = lag
        counters["lag_s"] = round(lag, 6)
        if lag > counters["max_lag_s"]:
            counters["max_lag_s"] = round(lag, 6)
        return self._t_first + (self._k + 1) * dt

    def _at_the_end(self) -> bool:
        """After the duration's last step: report the rate and end (the run ends with it)."""
        last = self._last_step
        if not (last and self._k >= last):
            return False
        self._finished()
        self.end(0)
        return True

    def _finished(self) -> None:
        wall_s = time.monotonic() - self._t_first
        rate = self._k / wall_s if wall_s > 0 else 0.0
        self.diag.counters.update(finished=1, wall_s=round(wall_s, 6), steps_per_wall_s=round(rate, 1))
        c = self.diag.counters
        behind = ""
        if not self._lockstep and (c["missed_steps"] or c["missed_commands"]):
            behind = (f"; behind the wall clock: {c['missed_steps']} steps and {c['missed_commands']} commands "
                      f"missed their period, largest lag {float(c['max_lag_s']) * 1e3:.1f} ms")
        self.get_logger().info(
            f"finished after {self._k} steps ({self._k * self.settings.dt:.4f} s simulated) in {wall_s:.3f} s "
            f"of wall time: {rate:.0f} steps/s, real-time factor {rate * self.settings.dt:.4f}{behind}"
        )

    def _fail(self, message: str) -> None:
        """End the run as failed (the host stops, the launcher reports ``message``)."""
        self._last_error = message
        self.end(1, message)

    def _status(self) -> tuple[int, str]:
        if self._last_error:
            return diagnostics.ERROR, self._last_error
        if self.diag.counters.get("rejected_nonfinite") or self.diag.counters.get("rejected_wrong_step"):
            return diagnostics.WARN, "rejected commands (see counters)"
        if self.diag.counters.get("missed_steps"):
            return diagnostics.WARN, f"step {self._k}; behind the wall clock (see missed_steps, max_lag_s)"
        return diagnostics.OK, f"step {self._k}"

    def finish(self) -> None:
        """Final diagnostics, then wait until the recorder has every message. A run stopped before its
        duration (interrupted, or a node failed) reports the wall time of the steps it made too."""
        if self._started and not self.diag.counters.get("finished") and self._k:
            wall_s = self._t_last - self._t_first
            if wall_s > 0:
                self.diag.counters.update(wall_s=round(wall_s, 6), steps_per_wall_s=round(self._k / wall_s, 1))
        # After a failure (a stalled controller never acknowledges) waiting long gains nothing.
        failed = bool(self._last_error)
        self.diag.finish(
            self._state_pub, self._clock_pub, self._boundary_pub, self._reposition_pub,
            timeout_s=2.0 if failed else diagnostics.ACK_TIMEOUT_S, report_loss=not failed,
        )


def main(args: list[str] | None = None) -> int:
    """Entry point ``segway_sim``: the plant alone in its process."""
    return process.run([SegwaySimNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
