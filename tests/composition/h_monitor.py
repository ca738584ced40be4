"""A node the paper's graph does not have, added to it through the graph table by the tests: it
republishes the barrier value h of every controller status on ``fxts/h``."""

from __future__ import annotations

from fxts_msgs.msg import ControllerStatus
from std_msgs.msg import Float64

from fxts_ros import qos, topics
from fxts_ros.component import Component
from fxts_ros.graph import Role, Stream
from fxts_ros.held_output import HeldOutput
from fxts_ros.host import Host

H_TOPIC = "fxts/h"

ROLE = Role("fxts_h_monitor", "h_monitor:HMonitor", publishes=(Stream(H_TOPIC, "std_msgs/msg/Float64"),),
            subscribes=(topics.CONTROLLER_STATUS,), managed=False, loop="none")
"""Its entry of the graph table: not managed, driven by what it receives. Outside the lifecycle it
has no start gate of its own: it holds what it would publish until the graph's readers of
``fxts/h`` (the recorder) are there, the number the launcher passes it as ``expected_subscribers``
(in an isolated run the recorder finds ``fxts/h`` only once the monitor is up)."""


class HMonitor(Component):
    """``fxts/h``: one Float64 per ControllerStatus, its ``h``."""

    def __init__(self, *, host: Host) -> None:
        super().__init__("fxts_h_monitor", host=host)
        readers = int(self.declare_parameter("expected_subscribers", 0).value)
        self._pub = self.stream_publisher(Float64, H_TOPIC, qos.STREAM)
        self._out = HeldOutput([self._pub], [readers])
        """Values received before the readers were there are kept until they are."""
        self.stream_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self._on_status, qos.STREAM_SUB_LATE)

    def _on_status(self, status: ControllerStatus) -> None:
        self._out.send(self._pub.publish, Float64(data=status.h))
