"""Run the node processes by hand (no launcher) in variants, to find where a lockstep step's time goes.

Each variant starts the recorder (optional), segway_sim, fxts_planner (optional) and
fxts_controller on a reserved localhost-only domain with the scenario's parameter file plus
overrides and extra environment variables, and reads the plant's own measured rate (its
``finished ... steps/s`` log line: steps over the wall time since state 0, discovery excluded).

Run: ``.venv/bin/python -m bench.graph_lab [--duration 0.3] [--repeat 3] VARIANT...``
(``--list`` shows the variants). Alternatives are interleaved, repeat by repeat, so that the
noise of this shared machine falls on all of them alike; medians are printed.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from fxts_analysis import scenarios
from fxts_bringup.processes import ros_env
from fxts_ros.workspace import node_executable as executable
from fxts_ros.domain import reserve_domain_id

_RATE = re.compile(r"finished after (\d+) steps .* in ([0-9.]+) s of wall time: (\d+) steps/s")


@dataclass
class Variant:
    """One configuration of the graph."""

    name: str
    recorder: bool = True
    planner: bool = True
    overrides: list[str] = field(default_factory=list)
    env: dict[str, str] = field(default_factory=dict)
    recorder_params: list[str] = field(default_factory=list)


def run_variant(v: Variant, *, duration_s: float, scenario: str = "paper1") -> dict[str, float]:
    """Run ``v`` once; return the plant's steps/s and the wall time."""
    sc = scenarios.load(scenario, overrides=v.overrides, duration_s=duration_s)
    # Launcher-owned settings, adjusted to the processes this variant starts.
    rec, plan = int(v.recorder), int(v.planner)
    sc.params["segway_sim"]["expected_subscribers"] = 1 + rec + plan
    sc.params["segway_sim"]["expected_readers"] = [
        "fxts_controller", *(["fxts_planner"] * plan), *(["fxts_recorder"] * rec)
    ]
    sc.params["fxts_controller"]["expected_subscribers"] = [1 + rec, rec]  # voltage, status
    sc.params["fxts_planner"]["expected_subscribers"] = 1 + rec  # reference
    if not v.planner:
        sc.params["fxts_controller"]["lockstep"] = False
    with reserve_domain_id() as domain_id, tempfile.TemporaryDirectory() as tmp:
        tmpd = Path(tmp)
        params = tmpd / "params.yaml"
        params.write_text(sc.params_yaml())
        env = ros_env(domain_id)
        env.update(v.env)
        procs: dict[str, subprocess.Popen] = {}
        logs = {}

        def start(name: str, argv: list[str]) -> None:
            logs[name] = open(tmpd / f"{name}.log", "wb")  # noqa: SIM115
            procs[name] = subprocess.Popen(argv, env=env, stdout=logs[name], stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL)

        try:
            if v.recorder:
                from fxts_bringup.recorder_watch import RecorderWatch  # noqa: PLC0415

                status = RecorderWatch(name="bench_recorder_status").connect(domain_id, env=env)
                start("fxts_recorder", [str(executable("fxts_bag", "fxts_recorder")), "--ros-args",
                                        "-p", f"out:={tmpd / 'run.mcap'}",
                                        *(a for p in v.recorder_params for a in ("-p", p))])
                status.wait_for(lambda st: st.state == "ready", 20.0)  # its subscriptions exist
                status.close()
            nodes = ["segway_sim", "fxts_controller"] + (["fxts_planner"] if v.planner else [])
            for n in nodes:
                start(n, [str(executable(n, n)), "--ros-args", "-p", "autostart:=true", "--params-file", str(params)])
            procs["segway_sim"].wait(timeout=300)
            for n in reversed(list(procs)):
                if procs[n].poll() is None:
                    procs[n].send_signal(signal.SIGINT)
            for n in procs:
                try:
                    procs[n].wait(timeout=30)
                except subprocess.TimeoutExpired:
                    procs[n].kill()
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait()
            for f in logs.values():
                f.close()
        text = (tmpd / "segway_sim.log").read_text(errors="replace")
        m = _RATE.search(text)
        if not m:
            msg = f"variant {v.name}: no rate in the plant's log:\n{text[-2000:]}"
            raise RuntimeError(msg)
        rec = ""
        if v.recorder:
            rec = (tmpd / "fxts_recorder.log").read_text(errors="replace").strip().splitlines()[-1:]
        return {"steps": int(m.group(1)), "wall_s": float(m.group(2)), "steps_per_s": float(m.group(3)),
                "recorder": rec}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="*")
    ap.add_argument("--duration", type=float, default=0.3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()
    table = VARIANTS
    if args.list or not args.variants:
        for k, v in table.items():
            print(f"{k:24s} {v}")
        return 0
    results: dict[str, list[float]] = {k: [] for k in args.variants}
    for r in range(args.repeat):
        for k in args.variants:
            res = run_variant(table[k], duration_s=args.duration)
            results[k].append(res["steps_per_s"])
            print(f"[{r}] {k:24s} {res['steps_per_s']:8.0f} steps/s  {res['recorder']}", flush=True)
    print(f"load average: {os.getloadavg()}")
    for k, rates in results.items():
        print(f"{k:24s} median {statistics.median(rates):8.0f} steps/s  ({', '.join(f'{x:.0f}' for x in rates)})")
    return 0


VARIANTS: dict[str, Variant] = {
    "full": Variant("full"),
    "no_recorder": Variant("no_recorder", recorder=False),
    "no_planner": Variant("no_planner", planner=False),
    "pair": Variant("pair", recorder=False, planner=False),
    "rec_slow_graph_poll": Variant("rec_slow_graph_poll", recorder_params=["graph_poll_s:=2.0"]),
    "rec_poll_3ms": Variant("rec_poll_3ms", recorder_params=["graph_poll_s:=2.0", "poll_s:=0.003"]),
    "full_udp": Variant("full_udp", env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}),
    "full_shm": Variant("full_shm", env={"FASTDDS_BUILTIN_TRANSPORTS": "SHM"}),
    "pair_udp": Variant("pair_udp", recorder=False, planner=False, env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}),
}

if __name__ == "__main__":
    sys.exit(main())
