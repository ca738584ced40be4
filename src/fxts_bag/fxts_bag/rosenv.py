"""In-process ROS set-up of the launcher's tools (replay, echo, hz, topics list)."""

from __future__ import annotations

import os
import signal

from fxts_ros.domain import discovery_env
from fxts_ros.workspace import ament_env


def use_domain(domain_id: int) -> None:
    """Point this process (before ``rclpy.init``) at ``domain_id`` with localhost discovery."""
    os.environ.update(discovery_env(domain_id, ament_env()))


class Stop:
    """SIGINT/SIGTERM set a flag instead of raising, so tools finish their output cleanly."""

    def __init__(self) -> None:
        self.requested = False
        signal.signal(signal.SIGINT, self)
        signal.signal(signal.SIGTERM, self)

    def __call__(self, _signum: int, _frame: object) -> None:
        self.requested = True
