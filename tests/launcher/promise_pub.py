"""A publisher whose final /diagnostics promise more than it sent, for the recorder's drain test.

Usage: promise_pub.py SENT PROMISED LINGER_S. Once a subscription matched, publishes SENT states
on /segway/state, then a final /diagnostics (``final``, ``published:segway/state = PROMISED``),
waits for the acknowledgements, prints ``sent`` and stays alive for LINGER_S seconds.
"""

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fxts_msgs.msg import SegwayState

from fxts_ros import qos


def main() -> int:
    sent, promised, linger_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("promise_pub")
    state = node.create_publisher(SegwayState, "/segway/state", qos.STREAM)
    diag = node.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    deadline = time.monotonic() + 30
    while state.get_subscription_count() < 1 or diag.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print("promise_pub: no subscriber", file=sys.stderr)
            return 1
        time.sleep(0.01)
    for k in range(sent):
        state.publish(SegwayState(step=k))
    values = [KeyValue(key="final", value="1"), KeyValue(key="published:segway/state", value=str(promised))]
    diag.publish(DiagnosticArray(status=[DiagnosticStatus(name="/promise_pub", values=values)]))
    for pub in (state, diag):
        pub.wait_for_all_acked()
    print("sent", flush=True)
    time.sleep(linger_s)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
