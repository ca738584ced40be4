"""fxts_estimator: the EKF of :mod:`fxts_estimator.ekf` between the sensor and the controller and planner.

A thin adapter. For every plant step it publishes the estimate as a ``fxts_msgs/SegwayState`` on
``segway/state_estimate`` (the same step and stamp as the plant's state, so the lockstep protocol is
unchanged: the controller answers the estimate of step k with the command of step k), the estimate at
each planning instant also on ``segway/boundary_state_estimate`` (for the planner), and the covariance of
every estimate a reading corrected on ``segway/state_estimate_covariance`` (``fxts_msgs/StateCovariance``).

Inputs: the sensor's ``segway/joint_states`` and ``segway/imu``, and of the plant's ``segway/state`` only
what a robot knows without measuring its state: the step, its stamp, and ``u_applied``, the voltage the
motor driver applied over the step that ended there (saturated, and delayed if the plant delays its
input), which is the input the prediction needs. The true ``p, v, theta, omega`` are never read.

Each step k, in order: predict from step k-1 with ``u_applied``; when a reading is due (the first state
at or after each instant ``j / rate_hz``, the sensor's rule) correct with the reading stamped at that
state, waiting for it in lockstep (in realtime, a reading not there yet is skipped and counted); publish.
In the step loop it comes after the sensor and before the planner and the controller
(``loop="update"``), so the sensor's reading of state k and this estimate of step k reach them within
step k; across processes the same order is kept by the waits, so both paths give the same numbers.

Not managed: outside the lifecycle it holds what it would publish until the graph's readers of its
three topics are there (``expected_subscribers``, passed by the launcher).
"""

from __future__ import annotations

import math
from collections import deque

from fxts_msgs.msg import SegwayState, StateCovariance
from sensor_msgs.msg import Imu, JointState

from fxts_estimator.ekf import Ekf
from fxts_estimator.parameters import PARAMS, settings_from
from fxts_ros import diagnostics, params, process, qos, topics
from fxts_ros.component import Component
from fxts_ros.held_output import HeldOutput
from fxts_ros.host import Host
from fxts_ros.samples import FRAME_ID, StateSample
from fxts_ros.timebase import ns_from_stamp

_new = tuple.__new__
_NS = 1_000_000_000


class EstimatorNode(Component):
    """Publishes the EKF's estimate of every step, with its covariance at every reading."""

    loop_part = "update"

    def __init__(self, *, host: Host) -> None:
        super().__init__("fxts_estimator", host=host)
        values = params.declare(self, PARAMS)
        self.settings = settings_from(values)
        self.ekf = Ekf(self.settings)
        self._lockstep = bool(values["lockstep"])
        self._period_ns = round(float(values["period_s"]) * _NS)  # type: ignore[arg-type]
        self._reading_ns = self.settings.period_ns
        self._dt_ns = round(self.settings.dt * _NS)
        self._est_pub = self.stream_publisher(SegwayState, topics.STATE_ESTIMATE, qos.STREAM)
        self._boundary_pub = self.stream_publisher(SegwayState, topics.BOUNDARY_STATE_ESTIMATE, qos.REFERENCE)
        self._cov_pub = self.stream_publisher(StateCovariance, topics.STATE_COVARIANCE, qos.STREAM)
        self._out = HeldOutput((self._est_pub, self._boundary_pub, self._cov_pub),
                               values["expected_subscribers"])  # type: ignore[arg-type]
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, samples=True)
        self.stream_subscription(Imu, topics.IMU, self._on_imu, qos.STREAM_SUB)
        self.stream_subscription(JointState, topics.JOINT_STATES, self._on_joints, qos.STREAM_SUB)
        self._ticks: deque[StateSample] = deque()
        self._imu: dict[int, Imu] = {}
        self._joints: dict[int, JointState] = {}
        self._last_t_ns = -1
        self._next_reading_ns = 0
        self._next_boundary_ns = 0
        self.skipped_readings = 0
        self.diag = diagnostics.Diagnostics(self, status=self._status)
        self.diag.track(self._est_pub, self._boundary_pub, self._cov_pub)

    # -- inputs (they store; poll() acts) ---------------------------------------------------
    def _on_state(self, state: StateSample) -> None:
        if state.t_ns > self._last_t_ns and (not self._ticks or state.t_ns > self._ticks[-1].t_ns):
            self._ticks.append(state)

    def _on_imu(self, msg: Imu) -> None:
        self._imu[ns_from_stamp(msg.header.stamp)] = msg

    def _on_joints(self, msg: JointState) -> None:
        self._joints[ns_from_stamp(msg.header.stamp)] = msg

    # -- work ---------------------------------------------------------------------------------
    def poll(self, now: float) -> float:
        look = self._out.next_look(now)
        if look < math.inf:
            return look  # what it computed waits for its readers (see HeldOutput)
        ticks = self._ticks
        while ticks:
            tick = ticks[0]
            t_ns = tick.t_ns
            reading = None
            if t_ns >= self._next_reading_ns:
                reading = self._reading(t_ns)
                if reading is None and self._lockstep:
                    return math.inf  # polled again when the reading is delivered
            ticks.popleft()
            self._estimate(tick, reading)
        return math.inf

    def _reading(self, t_ns: int) -> tuple[float, ...] | None:
        imu, joints = self._imu.get(t_ns), self._joints.get(t_ns)
        if imu is None or joints is None:
            return None
        y = [*joints.position[:2], *joints.velocity[:2], imu.angular_velocity.y]
        if self.settings.measure_pitch:
            q = imu.orientation
            y.append(2.0 * math.atan2(q.y, q.w))
        return tuple(float(v) for v in y)

    def _estimate(self, tick: StateSample, reading: tuple[float, ...] | None) -> None:
        t_ns, ekf = tick.t_ns, self.ekf
        if self._last_t_ns >= 0:
            for _ in range(max(1, round((t_ns - self._last_t_ns) / self._dt_ns))):
                ekf.predict(tick.u_applied)
        self._last_t_ns = t_ns
        if t_ns >= self._next_reading_ns:
            self._next_reading_ns = (t_ns // self._reading_ns + 1) * self._reading_ns
            for old in [t for t in self._imu if t <= t_ns]:
                del self._imu[old]
            for old in [t for t in self._joints if t <= t_ns]:
                del self._joints[old]
            if reading is None:
                self.skipped_readings += 1
            else:
                ekf.update(reading)
        p, v, th, om = ekf.x
        sample = _new(StateSample, (t_ns, tick.step, p, v, th, om, tick.u_applied, tick.lockstep, FRAME_ID))
        out = self._out
        out.send(self._est_pub.publish_sample, sample)
        if self._period_ns and t_ns >= self._next_boundary_ns:
            self._next_boundary_ns = (t_ns // self._period_ns + 1) * self._period_ns
            out.send(self._boundary_pub.publish_sample, sample)
        if reading is not None:
            cov = StateCovariance(step=tick.step, covariance=[float(c) for c in ekf.p.ravel()])
            cov.header.stamp.sec, cov.header.stamp.nanosec = t_ns // _NS, t_ns % _NS
            cov.header.frame_id = FRAME_ID
            out.send(self._cov_pub.publish, cov)


    def _status(self) -> tuple[int, str]:
        self.diag.counters["skipped_readings"] = self.skipped_readings
        if self.skipped_readings:
            return diagnostics.WARN, f"{self.skipped_readings} sensor instants without a reading (predicted only)"
        return diagnostics.OK, "estimating"

    def finish(self) -> None:
        """Final diagnostics (with the publish counts the summary checks), then the acknowledgements."""
        self.diag.finish()

def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_estimator``: the estimator alone in its process."""
    return process.run([EstimatorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
