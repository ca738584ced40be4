"""An outside tool that does not keep up: reliable, KEEP_ALL, taking one message every 20 ms
(``SLOW_SUBSCRIBER_SLEEP_S``).

Subscribes to /segway/state and /clock of the run on its domain, and prints how many messages it
got as JSON when stopped (SIGINT) or after the seconds given as its argument. With ``--on-go`` it
prints ``ready`` once started and subscribes when a line arrives on its standard input.
"""

from __future__ import annotations

import json
import os
import sys
import time

import rclpy
from fxts_msgs.msg import SegwayState
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from fxts_ros import topics

QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    rclpy.init()
    node = Node("slow_subscriber")
    got = {"states": 0, "clocks": 0}
    if "--on-go" in sys.argv:  # started ahead (imports done), it joins the graph when told to
        print("ready", flush=True)
        sys.stdin.readline()
    node.create_subscription(SegwayState, topics.STATE, lambda _m: got.__setitem__("states", got["states"] + 1), QOS)
    node.create_subscription(Clock, topics.CLOCK, lambda _m: got.__setitem__("clocks", got["clocks"] + 1), QOS)
    print("subscribed", flush=True)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            time.sleep(float(os.environ.get("SLOW_SUBSCRIBER_SLEEP_S", "0.02")))
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps(got), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
