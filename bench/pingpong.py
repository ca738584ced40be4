"""A bare cross-process ping-pong through rclpy and Fast DDS: the floor under the isolated graph.

``python -m bench.pingpong`` starts a pong process that returns every message it gets, then
sends ``SegwayState``-sized raw messages one at a time, each after the previous one came back,
with the same lean receive loop as the container (one reused wait set, raw takes, publishing
bytes): nothing but the round trip. Prints ``{"round_trips_per_s": ...}``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import rclpy
from fxts_msgs.msg import SegwayState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message

from fxts_ros import qos

__all__ = ["round_trips_per_s"]


def _loop(node: Node, sub, on_data, until: float) -> None:  # noqa: ANN001
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    while time.monotonic() < until:
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(50_000_000)
        while (got := sub.handle.take_message(SegwayState, True)) is not None:
            if on_data(got[0]):
                return


def _pong(seconds: float) -> None:
    rclpy.init()
    node = Node("pong")
    pub = node.create_publisher(SegwayState, "pong", qos.STREAM)
    sub = node.create_subscription(SegwayState, "ping", lambda _m: None, qos.STREAM_SUB, raw=True)
    _loop(node, sub, lambda data: pub.publish(data) and False, time.monotonic() + seconds)


def _ping(n: int) -> float:
    rclpy.init()
    node = Node("ping")
    pub = node.create_publisher(SegwayState, "ping", qos.STREAM)
    sub = node.create_subscription(SegwayState, "pong", lambda _m: None, qos.STREAM_SUB, raw=True)
    deadline = time.monotonic() + 30
    while (pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1) and time.monotonic() < deadline:
        time.sleep(0.01)
    data = serialize_message(SegwayState())
    count = [0]

    def back(_data: bytes) -> bool:
        count[0] += 1
        if count[0] >= n:
            return True
        pub.publish(data)
        return False

    t0 = time.perf_counter()
    pub.publish(data)
    _loop(node, sub, back, time.monotonic() + 60)
    return count[0] / (time.perf_counter() - t0)


def round_trips_per_s(*, n: int = 10000, env: dict[str, str] | None = None) -> float:
    """Round trips per second between two processes (run in a child to get a clean context)."""
    out = subprocess.run([sys.executable, "-m", "bench.pingpong", str(n)], capture_output=True, text=True,
                         timeout=120, env=env, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         check=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["round_trips_per_s"])


if __name__ == "__main__":
    if sys.argv[1:2] == ["pong"]:
        _pong(float(sys.argv[2]))
    else:
        count = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
        pong = subprocess.Popen([sys.executable, "-m", "bench.pingpong", "pong", "90"])
        try:
            print(json.dumps({"round_trips_per_s": _ping(count)}))
        finally:
            pong.kill()
            pong.wait()
