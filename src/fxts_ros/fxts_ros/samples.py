"""The 10 kHz streams as plain values: what the step loop hands from node to node.

Between nodes of one process the state, the command and the controller's status travel as these
tuples (ros2_control's state and command interfaces, in spirit): no message object is built for
a reader that takes the values directly. Each field is the message field of the same name
(``fxts_msgs/msg/SegwayState``, ...), with the header as ``t_ns`` (simulation time, integer
nanoseconds) and ``frame_id``; :mod:`fxts_ros.cdr` packs a sample into exactly the CDR bytes the
message would serialise to, and converts between samples and messages.

Plain data: no ROS import, so the nodes' ROS-free cores can take them too.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["FRAME_ID", "ClockSample", "CommandSample", "StateSample", "StatusSample"]

FRAME_ID = "base_link"
"""The frame of every state, command and status the graph publishes (REP 105's robot base)."""


class StateSample(NamedTuple):
    """``SegwayState``: the plant's state at step ``step`` (``t_ns = step * dt_ns``)."""

    t_ns: int
    step: int
    p: float
    v: float
    theta: float
    omega: float
    u_applied: float
    lockstep: bool
    frame_id: str


class CommandSample(NamedTuple):
    """``VoltageCommand`` answering the state of step ``step`` (stamped with that state's time)."""

    t_ns: int
    step: int
    u: float
    u_l: float
    u_m: float
    frame_id: str


class StatusSample(NamedTuple):
    """``ControllerStatus`` of the answer to the state of step ``step``."""

    t_ns: int
    step: int
    period: int
    mode: int
    h: float
    dist_to_target: float
    slack: float
    u_l: float
    u_m: float
    u: float
    qp_status: int
    solve_time_s: float
    frame_id: str


class ClockSample(NamedTuple):
    """``rosgraph_msgs/Clock``: the simulation time."""

    t_ns: int
