"""segway_frames: the robot in 3D, as ROS 2 transforms and a URDF, from the true state.

What robot_state_publisher and an odometry broadcaster do together, for the planar Segway
(:mod:`segway_sim.frames` has the frames and the geometry): on the first state at or after every
instant ``j / rate_hz`` it publishes one ``tf2_msgs/TFMessage`` on ``tf`` (``world -> base_link``,
``base_link -> left_wheel``, ``base_link -> right_wheel``, stamped with that state's time); at start,
the URDF on ``robot_description`` (``std_msgs/String``, transient local, as robot_state_publisher
latches it). Foxglove's 3D panel and rviz draw the robot from the two.

Not managed and not in the paper's graph: a scenario adds it with ``fxts_launch.frames: true``. It
holds its output until the graph's readers of its topics are there (``expected_subscribers``).
"""

from __future__ import annotations

from fxts_msgs.msg import SegwayState
from geometry_msgs.msg import TransformStamped
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from fxts_ros import diagnostics, params, process, qos, topics
from fxts_ros.component import Component
from fxts_ros.held_output import HeldOutput
from fxts_ros.host import Host
from fxts_ros.samples import StateSample
from fxts_ros.timebase import stamp_from_ns
from segway_sim.frames import Geometry, transforms, urdf
from segway_sim.frames_parameters import PARAMS, settings_from

__all__ = ["FramesNode", "main"]

class FramesNode(Component):
    """Publishes the robot's transforms at ``rate_hz`` and its URDF once."""

    loop_part = "update"

    def __init__(self, *, host: Host) -> None:
        super().__init__("segway_frames", host=host)
        values = params.declare(self, PARAMS)
        self.settings = settings_from(values)
        self.geometry = Geometry(wheel_radius_m=self.settings.wheel_radius_m)
        self._period_ns = self.settings.period_ns
        self._next_ns = 0
        self._pending: list[StateSample] = []
        self._tf_pub = self.stream_publisher(TFMessage, topics.TF, qos.STREAM)
        self._description_pub = self.stream_publisher(String, topics.ROBOT_DESCRIPTION, qos.REFERENCE)
        self._out = HeldOutput((self._tf_pub, self._description_pub), values["expected_subscribers"])  # type: ignore[arg-type]
        self.diag = diagnostics.Diagnostics(self, status=lambda: (diagnostics.OK, "publishing the frames"))
        self.diag.track(self._tf_pub, self._description_pub)
        self._description: String | None = String(data=urdf(self.geometry))
        """Sent with the first poll (nothing may be published before the host has wired the recorder)."""
        self.stream_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB, samples=True)

    def _on_state(self, state: StateSample) -> None:
        if state.t_ns >= self._next_ns:  # the first state at or after the next instant
            self._next_ns = (state.t_ns // self._period_ns + 1) * self._period_ns
            self._pending.append(state)

    def poll(self, now: float) -> float:
        pending, self._pending = self._pending, []
        out = self._out
        if self._description is not None:
            out.send(self._description_pub.publish, self._description)
            self._description = None
        for state in pending:
            out.send(self._tf_pub.publish, self._message(state))
        return out.next_look(now)

    def _message(self, state: StateSample) -> TFMessage:
        stamp = stamp_from_ns(state.t_ns)
        msg = TFMessage()
        for t in transforms(state.p, state.theta, self.geometry):
            ts = TransformStamped()
            ts.header.stamp = stamp
            ts.header.frame_id, ts.child_frame_id = t.parent, t.child
            tr, q = ts.transform.translation, ts.transform.rotation
            tr.x, tr.y, tr.z = t.translation
            q.x, q.y, q.z, q.w = t.rotation
            msg.transforms.append(ts)
        return msg

    def finish(self) -> None:
        """Final diagnostics (with the publish counts the summary checks), then the acknowledgements."""
        self.diag.finish()


def main(args: list[str] | None = None) -> int:
    """Entry point ``segway_frames``: the frames alone in their process."""
    return process.run([FramesNode], args)
