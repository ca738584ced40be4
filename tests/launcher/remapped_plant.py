"""A scripted plant of "another robot": its own topic names, which fxts_controller is remapped onto.

Publishes one plan on /other/plan, then states 1..N on /other/odom (one at a time, waiting for the
answer on /other/cmd, realtime-style stamps) and writes what came back as JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand
from rclpy.executors import SingleThreadedExecutor

from fxts_ros import qos

DT_NS = 100_000


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=20)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("other_plant")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    cmds: list[VoltageCommand] = []
    statuses: list[ControllerStatus] = []
    node.create_subscription(VoltageCommand, "/other/cmd", cmds.append, qos.STREAM_SUB)
    node.create_subscription(ControllerStatus, "/other/status", statuses.append, qos.STREAM_SUB)
    states = node.create_publisher(SegwayState, "/other/odom", qos.STREAM)
    plans = node.create_publisher(PlannerReference, "/other/plan", qos.REFERENCE)

    def spin_until(done, timeout_s: float) -> bool:  # noqa: ANN001
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return False
            ex.spin_once(timeout_sec=0.01)
        return True

    if not spin_until(lambda: states.get_subscription_count() > 0 and plans.get_subscription_count() > 0, 90.0):
        print("the controller never subscribed to /other/odom and /other/plan", file=sys.stderr)
        return 1
    plan = PlannerReference(period=0, step=0, period_s=0.2, z_reset=[-0.5, 0.0, 0.0, 0.0],
                            z_target=[0.0, 0.0, 0.0, 0.0], u_m=0.5, feasible=True)
    plan.header.frame_id = "base_link"
    plans.publish(plan)
    time.sleep(0.2)
    for step in range(1, args.steps + 1):
        s = SegwayState(step=step, p=0.3, v=0.5, theta=0.1, omega=0.5, lockstep=False)  # moving away: u_l != 0
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(step * DT_NS, 1_000_000_000)
        s.header.frame_id = "base_link"
        states.publish(s)
        if not spin_until(lambda step=step: any(c.step == step for c in cmds), 10.0):
            print(f"no answer to step {step}", file=sys.stderr)
            break
    spin_until(lambda: len(statuses) >= len(cmds), 2.0)
    with open(args.out, "w") as f:
        json.dump({"cmds": [{"step": c.step, "u": c.u, "u_m": c.u_m} for c in cmds],
                   "statuses": [{"step": s.step, "qp_status": s.qp_status, "h": s.h} for s in statuses]}, f)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
