"""segway_sim: the nonlinear Segway integrated at a fixed step and published as a ROS 2 node.

The node only moves numbers between messages and :mod:`segway_sim.integrator`; the pacing
(lockstep or realtime) is described in docs/protocol.md.
"""

from __future__ import annotations

import math
import time

from fxts_msgs.msg import SegwayState, VoltageCommand
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from fxts_ros import diagnostics, node_main, qos, topics
from fxts_ros.fast_take import FastTake
from fxts_ros.gate import Readers, gate_open
from fxts_ros.params import Param, declare, install_validator
from fxts_ros.timebase import stamp_from_ns
from segway_sim.integrator import rk4_step
from segway_sim.settings import PlantSettings

_D = PlantSettings()
PARAMS = (
    Param("x0", list(_D.x0), "Initial state [p m, v m/s, theta rad, omega rad/s]."),
    Param("dt", _D.dt, "Integration step [s], a whole number of ns (1e-4: 10 kHz).", min_value=1e-9, max_value=1.0),
    Param("u_max", _D.u_max, "Input saturation |u| <= u_max [V].", read_only=False, min_value=1e-9, max_value=1e3),
    Param("mode", _D.mode, "lockstep (wait for each command; deterministic) or realtime (wall clock)."),
    Param("duration_s", _D.duration_s, "Simulated time after which the plant stops by itself [s]; 0: never."),
    Param("command_timeout_s", _D.command_timeout_s, "Lockstep: wall time to wait for a command [s].", read_only=False),
    Param("expected_subscribers", _D.expected_subscribers, "State subscriptions to wait for before step 0."),
    Param("expected_readers", None, "Node names that must be among those subscriptions (default: any).",
          type=Parameter.Type.STRING_ARRAY),
    Param("start_timeout_s", _D.start_timeout_s, "Wall time to wait for the subscribers [s]."),
)


class SegwaySimNode(Node):
    """Publishes SegwayState and /clock every step; applies VoltageCommand (saturated)."""

    def __init__(self) -> None:
        super().__init__("segway_sim")
        values = declare(self, PARAMS)
        self.settings = PlantSettings.from_mapping(values)
        install_validator(self, values, PlantSettings.from_mapping, self._apply_settings)
        self._state_pub = self.create_publisher(SegwayState, topics.STATE, qos.STREAM)
        self._clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.STREAM)
        cmd_sub = self.create_subscription(VoltageCommand, topics.VOLTAGE, self._on_command, qos.STREAM_SUB_LATE)
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self)
        self._fast = FastTake(self, [cmd_sub], self._executor)

        s = self.settings
        self._x = tuple(float(v) for v in s.x0)
        self._k = 0
        self._u_applied = 0.0
        self._awaiting = 0  # lockstep: the step whose command is awaited
        self._command: float | None = None  # lockstep: valid command for step _awaiting
        self._latest_u = 0.0  # realtime: latest valid command, held
        self._lag_s = 0.0
        self._t_first = time.monotonic()  # wall time of state 0, for the achieved rate
        self._msg = SegwayState()
        self._msg.header.frame_id = "base_link"
        self._msg.lockstep = s.mode == "lockstep"
        self._clock_msg = Clock()
        self.diag.published.update({topics.STATE: 0, topics.CLOCK: 0})
        self.diag.counters.update(
            steps=0, rejected_nonfinite=0, rejected_wrong_step=0, saturated=0, lag_s=0.0, finished=0
        )
        self._last_error = ""

    # -- parameters ------------------------------------------------------------------------
    def _apply_settings(self, settings: object) -> None:
        assert isinstance(settings, PlantSettings)
        self.settings = settings

    # -- messages --------------------------------------------------------------------------
    def _publish_state(self) -> None:
        t_ns = self._k * self.settings.dt_ns
        stamp = stamp_from_ns(t_ns)
        m = self._msg
        m.header.stamp = stamp
        m.step = self._k
        m.p, m.v, m.theta, m.omega = self._x
        m.u_applied = self._u_applied
        self._state_pub.publish(m)
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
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

    # -- loops -----------------------------------------------------------------------------
    def run(self, stop: node_main.StopFlag) -> int:
        """Wait for the graph, then integrate until the duration or a stop request."""
        s = self.settings
        readers = [Readers(self._state_pub, s.expected_subscribers, s.expected_readers)]
        if not gate_open(self, readers, stop=stop, timeout_s=s.start_timeout_s, report=self._fail):
            return 0 if stop.requested else 1
        if s.mode == "lockstep":
            return self._run_lockstep(stop)
        return self._run_realtime(stop)

    def _run_lockstep(self, stop: node_main.StopFlag) -> int:
        last = self.settings.steps
        self._t_first = time.monotonic()
        self._publish_state()
        while True:
            u = self._await_command(stop)
            if u is None:
                return 0 if stop.requested else 1
            if last and self._k >= last:
                # The last state is answered too (its command is checked, never applied): the run
                # ends only when the controller, and on a boundary the planner, have acted on it,
                # so the final plan and command are in every recording, not only in a won race.
                break
            self._advance(u)
            self._publish_state()
        self._finished()
        return 0

    def _await_command(self, stop: node_main.StopFlag) -> float | None:
        """The valid command for step ``_k``; None on a stop request or after the timeout (logged)."""
        self._awaiting = self._k
        self._command = None
        # The first command also waits for the controller's own start gate (its readers
        # matching, docs/protocol.md): the graph is still connecting.
        wait_s = self.settings.command_timeout_s
        if self._k == 0:
            wait_s = max(wait_s, self.settings.start_timeout_s)
        deadline = time.monotonic() + wait_s
        spin = self._fast.spin
        while self._command is None:
            spin(0.05)
            if stop.requested:
                return None
            if self._command is None and time.monotonic() > deadline:
                self._fail(
                    f"no valid command for step {self._k} within {wait_s} s "
                    f"(is fxts_controller running on this domain?)"
                )
                return None
        return self._command

    def _run_realtime(self, stop: node_main.StopFlag) -> int:
        last = self.settings.steps
        dt = self.settings.dt
        spin = self._fast.spin
        t0 = self._t_first = time.monotonic()
        self._publish_state()
        while not stop.requested and (last == 0 or self._k < last):
            spin(0.0)
            now = time.monotonic() - t0
            due = (self._k + 1) * dt
            if now < due:
                spin(due - now)
                continue
            self._advance(self._latest_u)
            self._publish_state()
            self._lag_s = max(0.0, now - due)
            self.diag.counters["lag_s"] = round(self._lag_s, 6)
        self._finished()
        return 0

    def _finished(self) -> None:
        wall_s = time.monotonic() - self._t_first
        rate = self._k / wall_s if wall_s > 0 else 0.0
        self.diag.counters.update(finished=1, wall_s=round(wall_s, 6), steps_per_wall_s=round(rate, 1))
        self.get_logger().info(
            f"finished after {self._k} steps ({self._k * self.settings.dt:.4f} s simulated) in {wall_s:.3f} s "
            f"of wall time: {rate:.0f} steps/s, real-time factor {rate * self.settings.dt:.4f}"
        )

    def _fail(self, message: str) -> None:
        self._last_error = message
        self.get_logger().error(message)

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
    """Entry point ``segway_sim``."""
    return node_main.run(SegwaySimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
