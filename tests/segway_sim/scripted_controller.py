"""Scripted stand-in for fxts_controller in the plant's node tests.

Subscribes ``segway/state`` and answers each state k < ``--last`` with commands that depend only
on k (``--profile``) until the plant's final ``/diagnostics`` (``finished=1``) comes or the plant
leaves the graph, takes what is still queued, and writes one JSON file (``--out``):

- ``states``: ``[step, p, v, theta, omega, u_applied]`` per received state, floats as
  ``float.hex`` so two runs compare bit for bit;
- ``sent``: ``[state_k, step, u_hex]`` per published command, in publication order;
- ``t_wall``: monotonic receipt time of each state [s];
- ``diagnostics``: the key/values of the last plant diagnostics received.

Profiles: ``sine`` (one valid command per step, some beyond 25 V), ``big`` (40 V amplitude),
``faulty`` (``sine`` plus NaN, Inf, wrong-step, stale and duplicate commands), ``silent`` (listen
only).

It exits 0 once it has the plant's final diagnostics, else 1 with one line saying what it saw.
The end is what the plant reports (its final status, its departure), never a wall-clock guess:
500 lockstep steps took 1.3 s in one run here and 15 s in another, and one run managed 6 a second.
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
        self.taken = 0
        """Messages taken (states and diagnostics): a spin that takes none found nothing queued."""
        self._cmd = VoltageCommand()
        self._pub = self.create_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
        self.create_subscription(SegwayState, topics.STATE, self._on_state, qos.STREAM_SUB)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DIAGNOSTICS)

    def _on_state(self, msg: SegwayState) -> None:
        self.taken += 1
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
        self.taken += 1
        for status in msg.status:
            if status.name.endswith("segway_sim"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}
                self.diagnostics["_message"] = status.message
                self.finished = self.finished or self.diagnostics.get("finished") == "1"


def plant_present(node: Node) -> bool:
    """Whether the plant's state publisher is in the graph (it leaves when the plant's process ends)."""
    return node.count_publishers(topics.STATE) > 0


def drain(node: ScriptedController) -> None:
    """Take everything already queued: the plant is gone, so nothing more can come."""
    while True:
        before = node.taken
        rclpy.spin_once(node, timeout_sec=0.05)
        if node.taken == before:
            return


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--profile", choices=("sine", "big", "faulty", "silent"), default="sine")
    parser.add_argument("--last", type=int, default=0, help="answer only states k < last (0: all)")
    parser.add_argument("--timeout", type=float, default=300.0,
                        help="give up after this wall time [s] (only for a plant that never comes or hangs)")
    args = parser.parse_args()
    rclpy.init()
    node = ScriptedController(args.profile, args.last)
    give_up = time.monotonic() + args.timeout
    seen = False
    why = f"no final diagnostics from the plant within {args.timeout:g} s"
    try:
        # Until the plant's final status, or the plant leaves without one (nothing more can come).
        while not node.finished and time.monotonic() < give_up:
            rclpy.spin_once(node, timeout_sec=0.05)
            present = plant_present(node)
            if seen and not present:
                drain(node)
                why = f"the plant left without final diagnostics after {len(node.states)} states"
                break
            seen = seen or present
        # States published before the final diagnostics may still be queued (in realtime, under
        # load, hundreds): take them up to the plant's last step, or all there are once it left.
        if node.finished:
            last = int(node.diagnostics.get("steps", -1))
            while not (node.states and node.states[-1][0] >= last) and time.monotonic() < give_up:
                if not plant_present(node):
                    break
                rclpy.spin_once(node, timeout_sec=0.05)
        drain(node)
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(
                {"states": node.states, "sent": node.sent, "t_wall": node.t_wall, "diagnostics": node.diagnostics},
                fh,
            )
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if not node.finished:
        print(f"scripted_controller: {why}", flush=True)
    return 0 if node.finished else 1


if __name__ == "__main__":
    raise SystemExit(main())
