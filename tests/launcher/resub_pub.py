"""A paced SegwayState publisher for the recorder's re-subscription test.

Usage: resub_pub.py ID STEPS HZ (reliable|best_effort). Publishes STEPS states on /segway/state
with ``p = ID`` and ``step = k`` at HZ (0: as fast as it can), once a subscription matched; a reliable one then waits for
every acknowledgement. Prints one JSON line {"published": STEPS, "retries": N} and exits.

A reliable KEEP_ALL writer whose reader lags by more than its resource limits (5000 samples in
Fast DDS) blocks for ``max_blocking_time`` and then fails the publish (the sample is not written):
that is back-pressure from a lagging recorder, so the same message is published again.
"""

import argparse
import json
import sys
import time

import rclpy
from fxts_msgs.msg import SegwayState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("id", type=float)
    ap.add_argument("steps", type=int)
    ap.add_argument("hz", type=float)
    ap.add_argument("reliability", choices=["reliable", "best_effort"])
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("resub_pub")
    reliable = args.reliability == "reliable"
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(SegwayState, "/segway/state", profile)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print("resub_pub: no subscriber", file=sys.stderr)
            return 1
        time.sleep(0.01)
    msg = SegwayState(p=args.id)
    t0 = time.monotonic()
    retries = 0
    for k in range(args.steps):
        msg.step = k
        while True:
            try:
                pub.publish(msg)
                break
            except _rclpy.RCLError:
                if not reliable or time.monotonic() > deadline + 60:
                    raise
                retries += 1
                time.sleep(0.01)
        delay = t0 + (k + 1) / args.hz - time.monotonic() if args.hz > 0 else 0.0
        if delay > 0:
            time.sleep(delay)
    if reliable:
        pub.wait_for_all_acked()
    print(json.dumps({"published": args.steps, "retries": retries}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
