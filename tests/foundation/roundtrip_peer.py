"""Peer process of the message round-trip test.

``echo TYPE``: republish every message received on ``rt/in`` unchanged on ``rt/out``.
``drive TYPE N``: publish N filled messages on ``rt/in``, collect ``rt/out``, print one JSON line
``{"sent": N, "equal": M}`` where M counts echoes equal to what was sent.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

import fxts_msgs.msg

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def filled(msg_type: type, seed: int) -> object:
    """A message whose every field holds a distinct, seed-dependent value."""
    msg = msg_type()
    for i, (name, kind) in enumerate(msg_type.get_fields_and_field_types().items()):
        v = seed * 100 + i
        if name == "header":
            msg.header.stamp.sec = v
            msg.header.stamp.nanosec = 1000 + v
            msg.header.frame_id = f"frame{v}"
        elif kind == "boolean":
            setattr(msg, name, bool(v % 2))
        elif kind in ("uint8", "octet"):
            setattr(msg, name, v % 256)
        elif kind.startswith(("uint", "int")):
            setattr(msg, name, v)
        elif kind == "double":
            setattr(msg, name, v + 0.125)
        elif kind == "string":
            setattr(msg, name, f"text {v}")
        elif kind.startswith("double["):
            size = int(kind[7:-1])
            setattr(msg, name, [v + 0.5 * j for j in range(size)])
        elif kind == "sequence<double>":
            setattr(msg, name, [v - 0.25 * j for j in range(3 + seed % 5)])
        elif kind == "sequence<string>":
            setattr(msg, name, [f"item {v} {j}" for j in range(1 + seed % 4)])
        elif kind == "sequence<uint64>":
            setattr(msg, name, [v * 1000 + j for j in range(1 + seed % 4)])
        else:
            raise TypeError(f"no filler for {name}: {kind}")
    return msg


def main() -> int:
    mode, type_name = sys.argv[1], sys.argv[2]
    msg_type = getattr(fxts_msgs.msg, type_name)
    rclpy.init()
    node = Node(f"rt_{mode}")
    if mode == "echo":
        pub = node.create_publisher(msg_type, "rt/out", QOS)
        node.create_subscription(msg_type, "rt/in", pub.publish, QOS)
        end = time.monotonic() + float(sys.argv[3])
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        return 0
    n = int(sys.argv[3])
    received: list[object] = []
    pub = node.create_publisher(msg_type, "rt/in", QOS)
    node.create_subscription(msg_type, "rt/out", received.append, QOS)
    deadline = time.monotonic() + 20
    while (pub.get_subscription_count() < 1 or node.count_publishers("rt/out") < 1) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    sent = [filled(msg_type, s) for s in range(n)]
    for m in sent:
        pub.publish(m)
    while len(received) < n and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    equal = sum(1 for a, b in zip(sent, received) if a == b)
    print(json.dumps({"sent": n, "received": len(received), "equal": equal}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
