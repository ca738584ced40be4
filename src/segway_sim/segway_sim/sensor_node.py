"""segway_sensor: the Segway's wheel encoders and IMU as ROS 2 messages, read from the true state.

A thin adapter around :class:`segway_sim.sensor.SensorModel`: on the first state at or after every
sensor instant ``j / rate_hz`` it publishes one ``sensor_msgs/JointState`` (``left_wheel_joint`` and
``right_wheel_joint``: angle relative to the body [rad], rate [rad/s]) on ``segway/joint_states`` and one
``sensor_msgs/Imu`` on ``segway/imu``, both stamped with that state's time in frame ``base_link``. The
Imu's ``angular_velocity.y`` is the pitch rate (the model's pitch axis as base_link's y, REP 103), its
covariance the gyroscope's error variance; its orientation is the pitch about y with ``measure_pitch``,
else ``orientation_covariance[0] = -1`` (REP 145: not provided); it reports no acceleration
(``linear_acceleration_covariance[0] = -1``).

Not managed and not in the paper's graph: a scenario that asks for the sensor adds its role. In the step
loop it comes right after the plant (``loop="update"``): its readings of state k reach the nodes after it
within step k. Outside the lifecycle it has no start gate of its own: it holds its readings until the
graph's readers of its two topics are there (``expected_subscribers``, passed by the launcher).
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from fxts_msgs.msg import SegwayState
from sensor_msgs.msg import Imu, JointState

from fxts_ros import diagnostics, params, process, qos, topics
from fxts_ros.component import Component
from fxts_ros.held_output import HeldOutput
from fxts_ros.host import Host
from fxts_ros.samples import FRAME_ID, StateSample
from segway_sim.sensor import SensorModel
from segway_sim.sensor_parameters import PARAMS, settings_from

IMU, JOINT_STATES = topics.IMU, topics.JOINT_STATES
WHEELS = ["left_wheel_joint", "right_wheel_joint"]
_NS = 1_000_000_000


class SensorNode(Component):
    """Publishes Imu and JointState at ``rate_hz`` from the SegwayState stream."""

    loop_part = "update"

    def __init__(self, *, host: Host) -> None:
        super().__init__("segway_sensor", host=host)
        values = params.declare(self, PARAMS)
        self.settings = settings_from(values)
        self.model = SensorModel(self.settings)
        self._period_ns = self.settings.period_ns
        self._next_ns = 0
        variances = self.settings.variances()
        self._gyro_var = variances[4]
        self._pitch_var = variances[5] if self.settings.measure_pitch else -1.0
        self._pending: list[StateSample] = []
        self._imu_pub = self.stream_publisher(Imu, IMU, qos.STREAM)
        self._joint_pub = self.stream_publisher(JointState, JOINT_STATES, qos.STREAM)
        self._out = HeldOutput((self._imu_pub, self._joint_pub), values["expected_subscribers"])  # type: ignore[arg-type]
        self.diag = diagnostics.Diagnostics(self, status=lambda: (diagnostics.OK, "measuring"))
        self.diag.track(self._imu_pub, self._joint_pub)
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, samples=True)

    def _on_state(self, state: StateSample) -> None:
        if state.t_ns >= self._next_ns:  # the first state at or after the next sensor instant
            self._next_ns = (state.t_ns // self._period_ns + 1) * self._period_ns
            self._pending.append(state)

    def poll(self, now: float) -> float:
        pending, self._pending = self._pending, []
        out = self._out
        for state in pending:
            imu, joints = self._messages(state)
            out.send(self._imu_pub.publish, imu)
            out.send(self._joint_pub.publish, joints)
        return out.next_look(now)

    def _messages(self, state: StateSample) -> tuple[Imu, JointState]:
        y = self.model.measure((state.p, state.v, state.theta, state.omega))
        stamp = Time(sec=state.t_ns // _NS, nanosec=state.t_ns % _NS)
        joints = JointState()
        joints.header.stamp, joints.header.frame_id = stamp, FRAME_ID
        joints.name = WHEELS
        joints.position = [y[0], y[1]]
        joints.velocity = [y[2], y[3]]
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = stamp, FRAME_ID
        imu.angular_velocity.y = y[4]
        imu.angular_velocity_covariance[4] = self._gyro_var
        if self.settings.measure_pitch:
            imu.orientation.y, imu.orientation.w = math.sin(0.5 * y[5]), math.cos(0.5 * y[5])
            imu.orientation_covariance[4] = self._pitch_var
        else:
            imu.orientation_covariance[0] = -1.0
        imu.linear_acceleration_covariance[0] = -1.0
        return imu, joints

    def finish(self) -> None:
        """Final diagnostics (with the publish counts the summary checks), then the acknowledgements."""
        self.diag.finish()


def main(args: list[str] | None = None) -> int:
    """Entry point ``segway_sensor``: the sensor alone in its process."""
    return process.run([SensorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
