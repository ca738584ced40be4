"""A synthetic high-rate publisher for recorder tests: state, voltage, status and /clock per step.

Usage: synthetic_pub.py STEPS [--subscribers N]. Waits until its state publisher is matched to N
subscriptions, publishes STEPS steps as fast as it can (4 messages each), publishes a final
/diagnostics with ``published:<topic>`` counts, waits for every acknowledgement, then prints one
JSON line {"published": {...}, "seconds": s} and exits.
"""

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fxts_msgs.msg import ControllerStatus, SegwayState, VoltageCommand
from rosgraph_msgs.msg import Clock

from fxts_ros import qos, timebase


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("steps", type=int)
    ap.add_argument("--subscribers", type=int, default=1)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("synthetic_pub")
    pubs = {
        "/segway/state": (node.create_publisher(SegwayState, "/segway/state", qos.STREAM), SegwayState),
        "/segway/voltage": (node.create_publisher(VoltageCommand, "/segway/voltage", qos.STREAM), VoltageCommand),
        "/fxts/controller_status": (
            node.create_publisher(ControllerStatus, "/fxts/controller_status", qos.STREAM), ControllerStatus),
        "/clock": (node.create_publisher(Clock, "/clock", qos.STREAM), Clock),
    }
    diag = node.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() < args.subscribers for p, _ in pubs.values()) or \
            diag.get_subscription_count() < args.subscribers:
        if time.monotonic() > deadline:
            print("synthetic_pub: no subscriber", file=sys.stderr)
            return 1
        time.sleep(0.01)
    published = dict.fromkeys(pubs, 0)
    st, vc, cs, ck = SegwayState(), VoltageCommand(), ControllerStatus(), Clock()
    t0 = time.perf_counter()
    for k in range(args.steps):
        stamp = timebase.stamp_from_ns(k * 100_000)
        st.header.stamp = vc.header.stamp = cs.header.stamp = ck.clock = stamp
        st.step = vc.step = cs.step = k
        st.p = float(k)
        pubs["/segway/state"][0].publish(st)
        pubs["/clock"][0].publish(ck)
        pubs["/segway/voltage"][0].publish(vc)
        pubs["/fxts/controller_status"][0].publish(cs)
    seconds = time.perf_counter() - t0
    for t in pubs:
        published[t] = args.steps
    published["/diagnostics"] = 1
    values = [KeyValue(key=f"published:{t}", value=str(n)) for t, n in published.items()]
    diag.publish(DiagnosticArray(status=[DiagnosticStatus(name="/synthetic_pub", values=values)]))
    for p, _ in pubs.values():
        p.wait_for_all_acked()
    diag.wait_for_all_acked()
    print(json.dumps({"published": published, "seconds": seconds}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
