"""Throughput benchmark of the plant: RK4 steps per second, and segway_sim's state messages per
second in lockstep (against a minimal answering peer) and in realtime.

Run: ``.venv/bin/python bench/bench_sim.py`` (prints JSON). The node runs are separate processes
on a reserved, localhost-only ROS domain; the peer is this file run with ``--peer``.
"""

from __future__ import annotations

import argparse
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fxts_ros.domain import discovery_env, reserve_domain_id
from fxts_ros.workspace import node_executable
from segway_sim.integrator import rk4_step

__all__ = ["run"]

PLANT = node_executable("segway_sim")


def core_steps_per_s(*, steps: int = 20_000, repeats: int = 7, dt: float = 1e-4) -> float:
    """Median rate of a bare ``rk4_step`` loop (the plant's integration cost per step)."""
    rates = []
    for _ in range(repeats):
        x = (-1.0, 0.0, 0.1, 0.3)
        start = time.perf_counter()
        for k in range(steps):
            x = rk4_step(x, 5.0 if k & 1 else -5.0, dt)
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def _node_run(params: list[str], *, peer_args: list[str], stop_plant: bool) -> dict[str, float]:
    """Run the plant and a peer on a fresh domain; return the peer's JSON record."""
    with reserve_domain_id() as domain_id, tempfile.TemporaryDirectory() as tmp:
        env = discovery_env(domain_id)
        env["PYTHONUNBUFFERED"] = "1"
        out = Path(tmp) / "peer.json"
        peer = subprocess.Popen([sys.executable, __file__, "--peer", "--out", str(out), *peer_args], env=env)
        plant = subprocess.Popen(
            [str(PLANT), "--ros-args", "-p", "autostart:=true", "-p", "expected_subscribers:=1", *(a for p in params for a in ("-p", p))],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            peer.wait(timeout=60)
            if stop_plant and plant.poll() is None:
                plant.send_signal(signal.SIGINT)
            plant_out, _ = plant.communicate(timeout=20)
        finally:
            for proc in (peer, plant):
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        if peer.returncode != 0 or not out.exists():
            msg = f"benchmark peer failed (exit {peer.returncode}); plant said:\n{plant_out}"
            raise RuntimeError(msg)
        return json.loads(out.read_text())


def lockstep_states_per_s(*, wall_s: float = 2.0) -> dict[str, float]:
    """State messages per wall second of an unbounded lockstep run answered by the peer."""
    rec = _node_run([], peer_args=["--wall-s", str(wall_s)], stop_plant=True)
    return {"states_per_s": rec["states_per_s"], "states": rec["states"], "wall_s": rec["span_s"]}


def realtime_states_per_s(*, dt: float = 1e-4, duration_s: float = 2.0) -> dict[str, float]:
    """Achieved state rate of a realtime run (nominal ``1/dt``) and the plant's final lag."""
    params = ["mode:=realtime", f"dt:={dt}", f"duration_s:={duration_s}"]
    rec = _node_run(params, peer_args=["--until-finished"], stop_plant=False)
    # The plant publishes every step (it catches up when late), so its rate is its step count
    # over its wall time: the simulated duration plus the lag it ended with.
    plant_wall_s = duration_s + rec["lag_s"]
    return {
        "states_per_s": rec["published"] / plant_wall_s,
        "nominal_per_s": 1.0 / dt,
        "published": rec["published"],
        "received_by_peer": rec["states"],
        "plant_wall_s": plant_wall_s,
        "final_lag_s": rec["lag_s"],
    }


def run() -> dict:
    """Every measurement of this benchmark (rates in steps or messages per wall second)."""
    return {
        "core_rk4_steps_per_s": core_steps_per_s(),
        "node_lockstep": lockstep_states_per_s(),
        "node_realtime_10khz": realtime_states_per_s(dt=1e-4),
        "node_realtime_1khz": realtime_states_per_s(dt=1e-3),
    }


def _peer(out: str, wall_s: float, until_finished: bool) -> int:
    """Answer every state with u = 0 for its step; measure the state rate; write JSON to ``out``."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from fxts_msgs.msg import SegwayState, VoltageCommand

    from fxts_ros import qos, topics

    rclpy.init()
    node = rclpy.create_node("bench_sim_peer")
    pub = node.create_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
    cmd = VoltageCommand()
    times: list[float] = []
    diag: dict[str, str] = {}

    def on_state(msg: SegwayState) -> None:
        times.append(time.perf_counter())
        cmd.step = msg.step
        cmd.header.stamp = msg.header.stamp
        pub.publish(cmd)

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("segway_sim"):
                diag.update({kv.key: kv.value for kv in status.values})

    node.create_subscription(SegwayState, topics.STATE, on_state, qos.STREAM_SUB)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, qos.DIAGNOSTICS)
    deadline = time.perf_counter() + 30.0
    while time.perf_counter() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if until_finished and diag.get("finished") == "1":
            break
        if not until_finished and times and times[-1] - times[0] >= wall_s:
            break
    if until_finished:  # states still queued behind the final diagnostics
        while times and time.perf_counter() - times[-1] < 0.3:
            rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    span = times[-1] - times[0] if len(times) > 1 else float("nan")
    record = {
        "states": len(times),
        "span_s": span,
        "states_per_s": (len(times) - 1) / span if len(times) > 1 else 0.0,
        "lag_s": float(diag.get("lag_s", "nan")),
        "published": int(diag.get(f"published:{topics.STATE}", "0")),
    }
    Path(out).write_text(json.dumps(record))
    return 0 if len(times) > 1 else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--wall-s", type=float, default=2.0, help=argparse.SUPPRESS)
    parser.add_argument("--until-finished", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.peer:
        return _peer(args.out, args.wall_s, args.until_finished)
    print(json.dumps(run(), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
