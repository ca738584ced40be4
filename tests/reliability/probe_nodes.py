"""Outside node for the reliability tests: feeds a lone fxts_controller bad input, and asks the
controller and a lone segway_sim (namespace ``/p``) to change parameters, some bad.

Plays the plant for the controller: a valid reference for period 0, then states in and out of
sequence (NaN, Inf, 1e300, duplicates, old steps, a jump ahead, a stamp going backwards) and bad
references, then one more valid state after the parameter changes. Writes one JSON file: the
commands and statuses received, the parameter results, and the controller's last diagnostics.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from fxts_ros import qos, topics

DT_NS = 100_000  # 1e-4 s
VOLATILE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# The controller offers TRANSIENT_LOCAL: its answers reach the probe even if matching is late.
LATE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# (label, step, stamp step, values): states fed after the valid step 0, in this order.
STATES = [
    ("nan", 1, 1, (math.nan, 0.0, 0.0, 0.0)),
    ("inf", 2, 2, (0.0, 0.0, math.inf, 0.0)),
    ("huge", 3, 3, (1e300, -1e300, 1e300, 1e300)),
    ("duplicate", 3, 3, (0.0, 0.0, 0.0, 0.0)),
    ("old", 1, 1, (0.0, 0.0, 0.0, 0.0)),
    ("jump", 100, 100, (0.0, 0.0, 0.0, 0.0)),
    ("stamp_backwards", 4, 0, (0.0, 0.0, 0.0, 0.0)),
    ("valid", 4, 4, (-0.5, 0.0, 0.05, 0.0)),
]
BAD_REFERENCES = [
    ("nan", 1, [math.nan, 0.0, 0.0, 0.0], 0.0),
    ("inf", 1, [0.0, 0.0, 0.0, 0.0], math.inf),
    ("huge", 1, [1e9, 0.0, 0.0, 0.0], 0.0),
    ("older", 0, [0.0, 0.0, 0.0, 0.0], 0.0),  # after a valid period-1 reference is held
    ("second_plan", 1, [0.2, 0.0, 0.0, 0.0], 0.0),  # finite, but a second plan for the held period
]


class Probe(Node):
    def __init__(self) -> None:
        super().__init__("reliability_probe")
        self.state_pub = self.create_publisher(SegwayState, topics.STATE, VOLATILE)
        self.ref_pub = self.create_publisher(PlannerReference, topics.REFERENCE, qos.REFERENCE)
        self.cmds: list[dict] = []
        self.statuses: list[dict] = []
        self.diag: dict[str, str] = {}
        self.diag_message = ""
        self.create_subscription(VoltageCommand, topics.VOLTAGE, self._on_cmd, LATE)
        self.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self._on_status, LATE)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DIAGNOSTICS)

    def _on_cmd(self, m: VoltageCommand) -> None:
        self.cmds.append({"step": m.step, "u": m.u, "frame": m.header.frame_id})

    def _on_status(self, m: ControllerStatus) -> None:
        self.statuses.append({"step": m.step, "qp_status": m.qp_status, "u": m.u, "mode": m.mode,
                              "period": m.period, "u_m": m.u_m})

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            if st.name.endswith("fxts_controller"):
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag_message = st.message

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.02)

    def state(self, step: int, stamp_step: int, x: tuple[float, float, float, float], frame: str) -> None:
        m = SegwayState()
        t = stamp_step * DT_NS
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
        m.header.frame_id = frame
        m.step = step
        m.p, m.v, m.theta, m.omega = x
        m.lockstep = True
        self.state_pub.publish(m)

    def reference(self, period: int, z: list[float], u_m: float) -> None:
        m = PlannerReference()
        m.period = period
        m.step = period * 2000
        m.period_s = 0.2
        m.z_reset = [0.0] * 4
        m.z_target = z
        m.u_m = u_m
        m.feasible = True
        self.ref_pub.publish(m)


def set_params(node: Probe, target: str, changes: list[tuple[str, object]]) -> list[dict]:
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=20.0):
        return [{"name": n, "error": "no parameter service"} for n, _ in changes]
    out = []
    for name, value in changes:
        fut = client.set_parameters([Parameter(name, value=value)])
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
        res = fut.result().results[0] if fut.done() and fut.result() else None
        out.append({"name": name, "value": repr(value), "successful": bool(res and res.successful),
                    "reason": res.reason if res else "timeout"})
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rclpy.init()
    node = Probe()
    try:
        deadline = time.monotonic() + 60.0
        while (node.state_pub.get_subscription_count() < 1 or node.ref_pub.get_subscription_count() < 1
               or node.count_publishers(topics.VOLTAGE) < 1 or node.count_publishers(topics.CONTROLLER_STATUS) < 1):
            if time.monotonic() > deadline:
                print("probe: the controller did not appear within 60 s", file=sys.stderr)
                sys.exit(1)
            node.spin_for(0.05)
        node.spin_for(0.5)
        node.reference(0, [0.0, 0.0, 0.0, 0.0], 0.0)
        node.spin_for(0.3)
        node.state(0, 0, (-0.5, 0.0, 0.05, 0.0), "valid")
        node.spin_for(0.3)
        for label, step, stamp_step, x in STATES:
            node.state(step, stamp_step, x, label)
            node.spin_for(0.2)
        node.reference(1, [0.1, 0.0, 0.0, 0.0], 0.5)  # valid: held from now on
        node.spin_for(0.2)
        for _label, period, z, u_m in BAD_REFERENCES:
            node.reference(period, z, u_m)
            node.spin_for(0.1)
        params = {
            "fxts_controller": set_params(node, "/fxts_controller", [
                ("mode", "bogus"), ("w_delta", -1.0), ("c", 0.7), ("reference_timeout_s", 1.0),
                ("mode", "exponential")]),
            "segway_sim": set_params(node, "/p/segway_sim", [
                ("command_timeout_s", -1.0), ("u_max", float("nan")), ("x0", [5.0, 0.0, 0.0, 0.0]),
                ("command_timeout_s", 30.0)]),
        }
        # The accepted mode change must take effect: the next state is answered in that mode.
        node.state(5, 5, (-0.5, 0.0, 0.05, 0.0), "after_mode")
        node.spin_for(1.5)  # one more diagnostics period
        result = {"cmds": node.cmds, "statuses": node.statuses, "params": params, "diag": node.diag,
                  "diag_message": node.diag_message}
        with open(args.out, "w") as f:
            json.dump(result, f)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
