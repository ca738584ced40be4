"""A publisher with a stored history, for the inspection tools: /segway/state as the plant offers it
(reliable, TRANSIENT_LOCAL, deep), first STORED states at once, then RATE states a second until stopped.

Usage: history_pub.py STORED RATE [SKIP]. Prints ``live`` once the stored states are out. With SKIP,
every SKIP-th live step is left out (its number is used, the message is not sent): lost on purpose.
"""

import signal
import sys
import time

import rclpy
from fxts_msgs.msg import SegwayState

from fxts_ros import qos, timebase


def main() -> int:
    stored, rate = int(sys.argv[1]), float(sys.argv[2])
    skip = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    rclpy.init()
    node = rclpy.create_node("history_pub")
    pub = node.create_publisher(SegwayState, "/segway/state", qos.STREAM)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    msg = SegwayState()
    msg.header.frame_id = "base_link"
    step = 0

    def publish(*, live: bool = False) -> None:
        nonlocal step
        msg.step = step
        msg.header.stamp = timebase.stamp_from_ns(step * 100_000)
        if not (live and skip and step % skip == 0):
            pub.publish(msg)
        step += 1

    for _ in range(stored):
        publish()
    print("live", flush=True)
    next_t = time.monotonic()
    while not stop:
        publish(live=True)
        next_t += 1.0 / rate
        time.sleep(max(0.0, next_t - time.monotonic()))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
