"""segway_sim: the nonlinear Segway integrated at a fixed step and published as a ROS 2 node.

The node only moves numbers between messages and :mod:`segway_sim.integrator`; the pacing
(lockstep or realtime) is described in docs/protocol.md. It is a component: whatever hosts it
(its own process, or a container with the rest of the graph) calls :meth:`SegwaySimNode.poll`,
where it steps.

It is a managed node (:mod:`fxts_ros.managed`): ``configure`` validates the parameters and sets
the state to ``x0``; ``activate`` opens the start gate and steps; ``deactivate`` stops stepping
and publishing, holding the state (``activate`` resumes from it, the realtime clock re-anchored
so that no steps are made up); ``cleanup`` forgets the run (the next configure starts at ``x0``).
Without commands it never applies a stale or unbounded voltage: every command is saturated to
``u_max``; in lockstep it waits ``command_timeout_s`` for the command of each step and then ends
the run as failed; in realtime a command is applied for at most ``command_hold_s``, then 0 V
until a new one arrives (counted as ``stale_steps``).
"""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time
from fxts_msgs.msg import SegwayState, VoltageCommand
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from fxts_ros import container, diagnostics, qos, topics
from fxts_ros.container import Container
from fxts_ros.gate import Readers, StartGate
from fxts_ros.managed import ManagedComponent
from fxts_ros.timebase import NS_PER_S
from segway_sim.integrator import rk4_step
from segway_sim.parameters import PARAMS
from segway_sim.settings import PlantSettings



class SegwaySimNode(ManagedComponent):
    """Publishes SegwayState and /clock every step; applies VoltageCommand (saturated)."""

    ends_run = True

    def __init__(self, *, host: Container) -> None:
        super().__init__("segway_sim", host=host)
        self.declare_table(PARAMS, PlantSettings.from_mapping, self._apply_settings)
        self._apply_settings(PlantSettings())
        self._state_pub = self.stream_publisher(SegwayState, topics.STATE, qos.STREAM)
        self._clock_pub = self.stream_publisher(Clock, topics.CLOCK, qos.STREAM)
        # A command that comes while the plant is inactive is kept (never applied until it is active
        # again): in lockstep it answers the state the plant holds.
        self.stream_subscription(VoltageCommand, topics.VOLTAGE, self._on_command, qos.STREAM_SUB_LATE,
                                 while_inactive="keep")
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.published.update({topics.STATE: 0, topics.CLOCK: 0})
        self.diag.counters.update(
            steps=0, rejected_nonfinite=0, rejected_wrong_step=0, saturated=0, stale_steps=0, lag_s=0.0, finished=0
        )
        self._last_error = ""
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
        self._gate = StartGate(self, [Readers(self._state_pub, s.expected_subscribers, s.expected_readers)],
                               timeout_s=s.start_timeout_s)
        self._started = False
        self._resumed = False  # activated again after a deactivate: re-anchor the clocks
        self._x = tuple(float(v) for v in s.x0)
        self._k = 0
        self._u_applied = 0.0
        self._awaiting = 0  # lockstep: the step whose command is awaited
        self._command: float | None = None  # lockstep: valid command for step _awaiting
        self._deadline = math.inf  # lockstep: wall time by which that command must have come
        self._wait_s = 0.0
        self._latest_u = 0.0  # realtime: latest valid command, held for command_hold_s
        self._latest_at = -math.inf  # realtime: wall time it came
        self._lag_s = 0.0
        self._t_first = time.monotonic()  # wall time of state 0, for the achieved rate
        self.diag.counters["steps"] = 0

    # -- parameters ------------------------------------------------------------------------
    def _apply_settings(self, settings: object) -> None:
        assert isinstance(settings, PlantSettings)
        self.settings = settings
        self._lockstep = settings.mode == "lockstep"

    # -- messages --------------------------------------------------------------------------
    def _publish_state(self) -> None:
        # A fresh message each step: ownership passes to the subscribers in this process. The
        # values are ours and of the right types, so rosidl's per-field checks are skipped.
        sec, nanosec = divmod(self._k * self.settings.dt_ns, NS_PER_S)
        stamp = Time(sec=sec, nanosec=nanosec, check_fields=False)
        p, v, theta, omega = self._x
        m = SegwayState(header=Header(stamp=stamp, frame_id="base_link", check_fields=False), step=self._k,
                        p=p, v=v, theta=theta, omega=omega, u_applied=self._u_applied, lockstep=self._lockstep,
                        check_fields=False)
        self._state_pub.publish(m)
        self._clock_pub.publish(Clock(clock=stamp, check_fields=False))
        pub = self.diag.published
        pub[topics.STATE] += 1
        pub[topics.CLOCK] += 1

    def _on_command(self, msg: VoltageCommand) -> None:
        u = msg.u
        if not math.isfinite(u):
            self.diag.count("rejected_nonfinite")
            self.get_logger().warn(f"rejected a non-finite command (step {msg.step})", throttle_duration_sec=1.0)
            return
        if self.settings.mode == "lockstep":
            if msg.step != self._awaiting or self._command is not None:
                self.diag.count("rejected_wrong_step")
                self.get_logger().warn(
                    f"rejected a command for step {msg.step} while waiting for step {self._awaiting}",
                    throttle_duration_sec=1.0,
                )
                return
            self._command = u
        else:
            self._latest_u = u
            self._latest_at = time.monotonic()

    def _saturate(self, u: float) -> float:
        u_max = self.settings.u_max
        if u > u_max or u < -u_max:
            self.diag.count("saturated")
            return u_max if u > 0 else -u_max
        return u

    def _advance(self, u: float) -> None:
        self._u_applied = self._saturate(u)
        self._x = rk4_step(self._x, self._u_applied, self.settings.dt)  # type: ignore[arg-type]
        self._k += 1
        self.diag.counters["steps"] = self._k

    # -- work (driven by the container) -----------------------------------------------------
    def poll_active(self, now: float) -> float:
        """Open the start gate, then step: on each command (lockstep) or on the wall clock."""
        if self._resumed:
            self._resume(now)
        if not self._started:
            if not self._gate.is_open:
                failed = self._gate.check(now)
                if failed is not None:
                    self._fail(failed)
                return self._gate.next_check
            self._start(now)
        if self.settings.mode == "lockstep":
            return self._step_lockstep(now)
        return self._step_realtime(now)

    def _start(self, now: float) -> None:
        self._started = True
        self._t_first = now
        self._publish_state()
        # The first command also waits for the controller's own start gate (its readers
        # matching, docs/protocol.md): the graph is still connecting.
        s = self.settings
        self._expect(now, max(s.command_timeout_s, s.start_timeout_s))

    def _resume(self, now: float) -> None:
        """Activated again: the time spent inactive is not the controller's, nor due steps."""
        self._resumed = False
        self._deadline = now + self._wait_s
        self._t_first = now - self._k * self.settings.dt

    def _expect(self, now: float, wait_s: float) -> None:
        self._awaiting = self._k
        self._command = None
        self._wait_s = wait_s
        self._deadline = now + wait_s

    def _step_lockstep(self, now: float) -> float:
        u = self._command
        if u is None:
            if now > self._deadline:
                self._fail(f"no valid command for step {self._k} within {self._wait_s} s "
                           f"(is fxts_controller running on this domain?)")
            return self._deadline
        if self._at_the_end():
            # The last state is answered too (its command is checked, never applied): the run
            # ends only when the controller, and on a boundary the planner, have acted on it,
            # so the final plan and command are in every recording, not only in a won race.
            return math.inf
        self._advance(u)
        self._publish_state()
        self._expect(now, self.settings.command_timeout_s)
        return self._deadline

    def _step_realtime(self, now: float) -> float:
        if self._at_the_end():
            return math.inf
        dt = self.settings.dt
        due = self._t_first + (self._k + 1) * dt
        if now < due:
            return due
        u = self._latest_u
        if now - self._latest_at > self.settings.command_hold_s and self._latest_at > -math.inf:
            u = 0.0  # the controller went quiet: no stale voltage
            self.diag.count("stale_steps")
        self._advance(u)
        self._publish_state()
        self._lag_s = max(0.0, now - due)
        self.diag.counters["lag_s"] = round(self._lag_s, 6)
        return self._t_first + (self._k + 1) * dt

    def _at_the_end(self) -> bool:
        """After the duration's last step: report the rate and end (the run ends with it)."""
        last = self.settings.steps
        if not (last and self._k >= last):
            return False
        self._finished()
        self.end(0)
        return True

    def _finished(self) -> None:
        wall_s = time.monotonic() - self._t_first
        rate = self._k / wall_s if wall_s > 0 else 0.0
        self.diag.counters.update(finished=1, wall_s=round(wall_s, 6), steps_per_wall_s=round(rate, 1))
        self.get_logger().info(
            f"finished after {self._k} steps ({self._k * self.settings.dt:.4f} s simulated) in {wall_s:.3f} s "
            f"of wall time: {rate:.0f} steps/s, real-time factor {rate * self.settings.dt:.4f}"
        )

    def _fail(self, message: str) -> None:
        """End the run as failed (the container stops, the launcher reports ``message``)."""
        self._last_error = message
        self.end(1, message)

    def _status(self) -> tuple[int, str]:
        if self._last_error:
            return diagnostics.ERROR, self._last_error
        if self.diag.counters.get("rejected_nonfinite") or self.diag.counters.get("rejected_wrong_step"):
            return diagnostics.WARN, "rejected commands (see counters)"
        return diagnostics.OK, f"step {self._k}"

    def finish(self) -> None:
        """Final diagnostics, then wait until the recorder has every message."""
        # After a failure (a stalled controller never acknowledges) waiting long gains nothing.
        failed = bool(self._last_error)
        self.diag.finish(
            self._state_pub, self._clock_pub,
            timeout_s=2.0 if failed else diagnostics.ACK_TIMEOUT_S, report_loss=not failed,
        )


def main(args: list[str] | None = None) -> int:
    """Entry point ``segway_sim``: the plant alone in its process."""
    return container.run([SegwaySimNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
