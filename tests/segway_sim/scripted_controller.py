"""Scripted stand-in for fxts_controller in the plant's node tests.

Subscribes ``segway/state`` and answers each state k < ``--last`` with commands that depend only
on k (``--profile``), then waits for the plant's final ``/diagnostics`` (``finished=1``) and
writes one JSON file (``--out``):

- ``states``: ``[step, p, v, theta, omega, u_applied]`` per received state, floats as
  ``float.hex`` so two runs compare bit for bit;
- ``sent``: ``[state_k, step, u_hex]`` per published command, in publication order;
- ``t_wall``: monotonic receipt time of each state [s];
- ``diagnostics``: the key/values of the last plant diagnostics received.

Profiles: ``sine`` (one valid command per step, some beyond 25 V), ``big`` (40 V amplitude),
``faulty`` (``sine`` plus NaN, Inf, wrong-step, stale and duplicate commands), ``silent`` (listen
only).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from fxts_msgs.msg import SegwayState, VoltageCommand
from rclpy.node import Node

from fxts_ros import qos, topics


def sine(k: int) -> float:
    """The valid command of step k (reaches 30 + 20 sin > 25 V every 50 steps)."""
    return 20.0 * math.sin(k / 37.0) + 30.0 * (k % 50 == 0)


def big(k: int) -> float:
    """A command saturating about half of the time at u_max = 25 V."""
    return 40.0 * math.sin(k / 23.0)


def faulty(k: int, last: int) -> list[tuple[int, float]]:
    """``(step, u)`` commands for state k: invalid ones around the one valid ``(k, sine(k))``."""
    before: list[tuple[int, float]] = []
    if k % 7 == 3:
        before.append((k, math.nan))
    if k % 11 == 5:
        before.append((k, math.inf))
    if k % 13 == 6:
        before.append((k, -math.inf))
    if k % 5 == 2:
        before.append((k + 1, 1.0))  # for a step not yet reached
    if k % 9 == 4 and k > 0:
        before.append((k - 1, -3.0))  # stale: the previous step, already applied
    after = []
    # A second command for step k; not after the last one, which the plant never reads.
    if k % 4 == 1 and k + 1 < last:
        after.append((k, sine(k) + 5.0))
    return [*before, (k, sine(k)), *after]


def commands(profile: str, k: int, last: int) -> list[tuple[int, float]]:
    """Every ``(step, u)`` that ``profile`` publishes in answer to state k."""
    if profile == "sine":
        return [(k, sine(k))]
    if profile == "big":
        return [(k, big(k))]
    if profile == "faulty":
        return faulty(k, last)
    return []


class ScriptedController(Node):
    """Answers states by the script; records states, commands and the plant's diagnostics."""

    def __init__(self, profile: str, last: int) -> None:
        super().__init__("scripted_controller")
        self.profile = profile
        self.last = last
        self.states: list[list[object]] = []
        self.t_wall: list[float] = []
        self.sent: list[list[object]] = []
        self.diagnostics: dict[str, str] = {}
        self.finished = False
        self._cmd = VoltageCommand()
        self._pub = self.create_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
        self.create_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DIAGNOSTICS)

    def _on_state(self, msg: SegwayState) -> None:
        self.t_wall.append(time.monotonic())
        k = msg.step
        self.states.append([k, *(float(x).hex() for x in (msg.p, msg.v, msg.theta, msg.omega, msg.u_applied))])
        if self.last and k >= self.last:
            return
        cmd = self._cmd
        cmd.header.stamp = msg.header.stamp
        for step, u in commands(self.profile, k, self.last):
            cmd.step = step
            cmd.u = u
            cmd.u_m = 0.0
            cmd.u_l = u
            self._pub.publish(cmd)
            self.sent.append([k, step, u.hex()])

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("segway_sim"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}
                self.diagnostics["_message"] = status.message
                self.finished = self.finished or self.diagnostics.get("finished") == "1"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--profile", choices=("sine", "big", "faulty", "silent"), default="sine")
    parser.add_argument("--last", type=int, default=0, help="answer only states k < last (0: all)")
    parser.add_argument("--timeout", type=float, default=30.0, help="give up after this wall time [s]")
    args = parser.parse_args()
    rclpy.init()
    node = ScriptedController(args.profile, args.last)
    deadline = time.monotonic() + args.timeout
    try:
        while not node.finished and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        # Drain what is still queued (states published before the final diagnostics), up to the
        # plant's last step: under load hundreds of realtime states can still be waiting.
        last = int(node.diagnostics.get("steps", -1)) if node.finished else -1
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not (node.states and node.states[-1][0] >= last):
            rclpy.spin_once(node, timeout_sec=0.02)
        end = time.monotonic() + 0.1
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(
                {"states": node.states, "sent": node.sent, "t_wall": node.t_wall, "diagnostics": node.diagnostics},
                fh,
            )
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if node.finished else 1


if __name__ == "__main__":
    raise SystemExit(main())
