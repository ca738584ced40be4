"""Counts raw messages on known fxts topics until the expected numbers arrive (or a timeout).

Usage: count_sub.py '{"/segway/state": 4001, ...}' TIMEOUT_S. Prints "ready" once subscribed,
then one JSON line of counts; exit 0 when every count matched, 1 otherwise.
"""

import json
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fxts_bag.recorded_topics import import_type, known_topics


def main() -> int:
    expected = json.loads(sys.argv[1])
    timeout_s = float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("count_sub")
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    types = {name: t for name, (t, _d) in known_topics().items()}
    subs = {}
    for topic in expected:
        cls = import_type(types[topic])
        subs[topic] = (node.create_subscription(cls, topic, lambda _m: None, qos, raw=True), cls)
    counts = dict.fromkeys(expected, 0)
    print("ready", flush=True)
    deadline = time.monotonic() + timeout_s
    while counts != expected and time.monotonic() < deadline:
        got = 0
        for topic, (sub, cls) in subs.items():
            while sub.handle.take_message(cls, True) is not None:
                counts[topic] += 1
                got += 1
        if not got:
            time.sleep(0.001)
    print(json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if counts == expected else 1


if __name__ == "__main__":
    sys.exit(main())
