"""A paced SegwayState publisher for the recorder's re-subscription test.

Usage: resub_pub.py ID STEPS HZ (reliable|best_effort) [--hold-at K]. Publishes STEPS states on
/segway/state with ``p = ID`` and ``step = k`` at HZ (0: as fast as it can), once a subscription
matched (printing ``publishing``); a reliable one then waits for every acknowledgement. With
``--hold-at K`` it stops after K states until a second subscription of its topic has matched (the
recorder re-subscribed), printing ``holding`` and ``resubscribed``. Prints one JSON line
{"published": STEPS, "retries": N} and exits.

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


def _subscribed(pub, count: int, timeout_s: float) -> bool:  # noqa: ANN001
    """Wait until ``pub`` has ``count`` matched subscriptions; False after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while pub.get_subscription_count() < count:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("id", type=float)
    ap.add_argument("steps", type=int)
    ap.add_argument("hz", type=float)
    ap.add_argument("reliability", choices=["reliable", "best_effort"])
    ap.add_argument("--hold-at", type=int, default=-1)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("resub_pub")
    reliable = args.reliability == "reliable"
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(SegwayState, "/segway/state", profile)
    deadline = time.monotonic() + 20
    if not _subscribed(pub, 1, 20.0):
        print("resub_pub: no subscriber", file=sys.stderr)
        return 1
    msg = SegwayState(p=args.id)
    print("publishing", flush=True)
    t0 = time.monotonic()
    retries = 0
    for k in range(args.steps):
        if k == args.hold_at:
            print("holding", flush=True)
            if not _subscribed(pub, 2, 60.0):
                print("resub_pub: no second subscription within 60 s", file=sys.stderr)
                return 1
            print("resubscribed", flush=True)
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
