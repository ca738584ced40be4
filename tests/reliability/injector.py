"""Outside node joining a launcher run on purpose: bad states, references and commands.

Every ``--every``-th plant state k (frame ``base_link``) triggers, all with frame ``injector``:
states that are old (k-3), a duplicate (k-1), a jump ahead (k+10**6) or carry a stamp that goes
backwards, with NaN, Inf or 1e300 values; references with NaN, Inf or 1e9 entries, and (from
period 1) valid-looking ones older than the held plan; commands that are NaN or Inf for step k,
or finite for the wrong step (k-5, k+10**6) and duplicated (k-1). Prints its counts as JSON on exit.

The jump is far beyond any step of the run: the injector lags behind the plant under load, and a
finite command for exactly the step the plant waits for would be applied (rclpy gives no publisher
identity, docs/reliability.md); that known limit is not what this injector tests. For the same
reason it reads the state with a short history (it skips states rather than falling far behind) and
triggers only up to the step given as its third argument, well before the end of the run, so that
what it sends reaches the graph while it still runs. Arguments: every, seconds, last trigger step.
"""

from __future__ import annotations

import json
import math
import sys
import time

import rclpy
from fxts_msgs.msg import PlannerReference, SegwayState, VoltageCommand
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from fxts_ros import topics

DT_NS = 100_000
PERIOD_STEPS = 2000
# What the graph offers: the plant's command and the controller's reference subscriptions are
# TRANSIENT_LOCAL and would not match a VOLATILE publisher at all.
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
READ_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
AHEAD = 10**6


def stamp(msg, step: int) -> None:  # noqa: ANN001
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(step, 0) * DT_NS, 1_000_000_000)
    msg.header.frame_id = "injector"


class Injector(Node):
    def __init__(self, every: int, last_trigger: int) -> None:
        super().__init__("reliability_injector")
        self.every = every
        self.last_trigger = last_trigger
        self.states = self.create_publisher(SegwayState, topics.STATE, QOS)
        self.refs = self.create_publisher(PlannerReference, topics.REFERENCE, QOS)
        self.cmds = self.create_publisher(VoltageCommand, topics.VOLTAGE, QOS)
        self.create_subscription(SegwayState, topics.STATE, self.on_state, READ_QOS)
        self.sent = {"states": 0, "references": 0, "commands": 0}
        self.last_seen = -1

    def on_state(self, m: SegwayState) -> None:
        if m.header.frame_id != "base_link" or m.step % self.every or not 10 <= m.step <= self.last_trigger:
            return
        k = int(m.step)
        self.last_seen = k
        bad = (math.nan, math.inf, 1e300)
        for step, stamp_step in ((k - 3, k - 3), (k - 1, k - 1), (k + AHEAD, k + AHEAD), (k - 2, 0)):
            s = SegwayState()
            stamp(s, stamp_step)
            s.step = step
            s.p, s.v, s.theta, s.omega = bad[step % 3], 0.0, bad[(step + 1) % 3], 0.0
            s.lockstep = True
            self.states.publish(s)
            self.sent["states"] += 1
        i = k // PERIOD_STEPS
        refs = [([math.nan, 0.0, 0.0, 0.0], 0.0, i), ([0.0] * 4, math.inf, i + 1), ([1e9, 0.0, 0.0, 0.0], 0.0, i)]
        if i >= 1:
            refs.append(([0.0] * 4, 0.0, i - 1))  # finite, but older than the plan held
        for z, u_m, period in refs:
            r = PlannerReference()
            stamp(r, k)
            r.period, r.step, r.period_s = period, period * PERIOD_STEPS, 0.2
            r.z_target, r.z_reset, r.u_m, r.feasible = z, [0.0] * 4, u_m, True
            self.refs.publish(r)
            self.sent["references"] += 1
        for step, u in ((k, math.nan), (k, math.inf), (k - 5, 1.0), (k + AHEAD, -1.0), (k - 1, 2.0)):
            c = VoltageCommand()
            stamp(c, step)
            c.step, c.u, c.u_l, c.u_m = step, u, u, 0.0
            self.cmds.publish(c)
            self.sent["commands"] += 1


def main() -> None:
    every = int(sys.argv[1]) if len(sys.argv) > 1 else 250
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    last_trigger = int(sys.argv[3]) if len(sys.argv) > 3 else 2**62
    rclpy.init()
    node = Injector(every, last_trigger)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({**node.sent, "last_seen": node.last_seen}), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
