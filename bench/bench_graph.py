"""The whole graph through the launcher: lockstep exchanges per second and realtime latency.

Lockstep: ``launch.py run`` of scenario paper1 (recording on), composed in one container (the
default) and with one process per node (``--isolated``), interleaved repeat by repeat with a bare
cross-process ping-pong (:mod:`bench.pingpong`) so that the machine's noise falls on all alike.
The rate is ``exchanges_per_s`` of summary.json: the plant's own count of state -> command ->
state exchanges over its wall time from state 0 to the last state (start-up excluded). Every run
also checks ``messages_recorded == messages_published`` per topic.

Realtime: the same with ``--mode realtime``; from the MCAP, using each message's publish time
(one clock for all nodes): the controller's achieved command rate and the state -> command latency
(publish time of the command for step k minus that of state k, every step, the boundary steps,
where the plan is made, included and also shown alone); from the plant's final diagnostics, how far
its simulated time was behind the wall clock at the end and at worst, and the deadline misses as a
control engineer counts them: steps taken after their period had ended, and steps that went ahead
without the command answering the state before them; from the step loop's own line in the
container's log, the work of each step (the plant's step to the controller's command, waits
excluded).

Demo: the wall time of ``make demo``'s command (paper1, 5 s simulated, plots included) on a
set-up checkout, from start to the last line.
"""

from __future__ import annotations

import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import pingpong
from fxts_bringup.processes import ros_env
from fxts_ros.domain import reserve_domain_id

__all__ = ["compositions", "demo", "lockstep_run", "realtime", "step_of_cdr"]

ROOT = Path(__file__).resolve().parent.parent
COMPOSED_S = 5.0  # simulated seconds of a composed lockstep run (about 5 s of wall time)
ISOLATED_S = 1.0  # ... of an isolated one (about 8 s)


def _launch(out: Path, *args: str, plots: bool = False) -> dict:
    cmd = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper1", "--out", str(out),
           "--quiet", *([] if plots else ["--no-plots"]), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    if proc.returncode != 0:
        msg = f"launch.py failed ({proc.returncode}): {proc.stderr[-1500:]}{proc.stdout[-1500:]}"
        raise RuntimeError(msg)
    return json.loads((out / "summary.json").read_text())


def _all_recorded(summary: dict) -> bool:
    rec, pub = summary["messages_recorded"], summary["messages_published"]
    return all(rec.get(t, 0) == n for t, n in pub.items()) and not summary["messages_missing"]


def lockstep_run(options: tuple[str, ...], duration_s: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        summary = _launch(Path(tmp), "--duration", str(duration_s), *options)
    return {"exchanges_per_s": summary["exchanges_per_s"], "loop_real_time_factor": summary["loop_real_time_factor"],
            "wall_time_s": summary["wall_time_s"], "all_recorded": _all_recorded(summary),
            "messages_recorded": sum(summary["messages_recorded"].values())}


def compositions(*, repeats: int = 3) -> dict:
    """Composed and isolated lockstep and the bare ping-pong, interleaved; medians and ratios."""
    runs: dict[str, list] = {"composed": [], "isolated": [], "pingpong": []}
    for _ in range(repeats):
        runs["composed"].append(lockstep_run((), COMPOSED_S))
        runs["isolated"].append(lockstep_run(("--isolated",), ISOLATED_S))
        with reserve_domain_id() as domain:
            runs["pingpong"].append(pingpong.round_trips_per_s(env=ros_env(domain)))
    med = {k: statistics.median(r["exchanges_per_s"] for r in runs[k]) for k in ("composed", "isolated")}
    ping = statistics.median(runs["pingpong"])
    return {
        "composed": {"exchanges_per_s": med["composed"], "real_time_factor": med["composed"] * 1e-4,
                     "duration_s": COMPOSED_S, "all_recorded": all(r["all_recorded"] for r in runs["composed"])},
        "isolated": {"exchanges_per_s": med["isolated"], "real_time_factor": med["isolated"] * 1e-4,
                     "duration_s": ISOLATED_S, "all_recorded": all(r["all_recorded"] for r in runs["isolated"])},
        "pingpong_round_trips_per_s": ping,
        "composed_over_isolated": med["composed"] / med["isolated"],
        "isolated_over_pingpong": med["isolated"] / ping,
        "runs": runs,
    }


def demo() -> dict:
    """Wall time of the demo's own command, plots included (the set-up check excluded)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        summary = _launch(Path(tmp), plots=True)
        return {"wall_s": time.monotonic() - t0, "sim_time_s": summary["sim_time_s"],
                "all_recorded": _all_recorded(summary)}


def step_of_cdr(data: bytes) -> int:
    """``step`` of a SegwayState or VoltageCommand in CDR (both begin with a Header, then the step)."""
    from fxts_ros.cdr import LAYOUTS  # noqa: PLC0415
    from fxts_msgs.msg import VoltageCommand  # noqa: PLC0415

    return LAYOUTS[VoltageCommand].unpack(data).step


_WORK = re.compile(r"fxts step loop: (\d+) steps; work per step .*? p50 (\d+) us, p99 (\d+) us, p99\.9 (\d+) us, "
                   r"max (\d+) us")


def step_loop_work(log_dir: Path) -> dict | None:
    """The step loop's own account of its steps' work, from the log of the process that hosted the plant."""
    for log in sorted(log_dir.glob("*.log")):
        m = _WORK.search(log.read_text(errors="replace"))
        if m:
            n, p50, p99, p999, top = (int(v) for v in m.groups())
            return {"steps": n, "p50_us": p50, "p99_us": p99, "p999_us": p999, "max_us": top}
    return None


def realtime(*, duration_s: float = 5.0, dt: float = 1e-4, options: tuple[str, ...] = ()) -> dict:
    """Achieved rate, wall-clock tracking, latency, deadline misses and step work of one realtime run at ``dt``."""
    from mcap.reader import make_reader  # noqa: PLC0415

    from fxts_analysis.summary import load_run  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        summary = _launch(out, "--mode", "realtime", "--duration", str(duration_s),
                          "--set", f"segway_sim.dt={dt}", *options)
        state_pub: dict[int, int] = {}
        cmd_pub: dict[int, int] = {}
        with open(out / "run.mcap", "rb") as f:
            for _s, channel, msg in make_reader(f).iter_messages(topics=["/segway/state", "/segway/voltage"]):
                target = state_pub if channel.topic == "/segway/state" else cmd_pub
                target.setdefault(step_of_cdr(msg.data), msg.publish_time)
        plant = load_run(out / "run.mcap").diagnostics.get("/segway_sim", {})
        work = step_loop_work(out / "logs")
    steps = sorted(state_pub)
    period_steps = round(0.2 / dt)
    answered = [k for k in steps if k in cmd_pub]
    lat = np.array([cmd_pub[k] - state_pub[k] for k in answered], dtype=np.float64) / 1e3
    boundary = np.array([cmd_pub[k] - state_pub[k] for k in answered if k % period_steps == 0], dtype=np.float64) / 1e3
    cmd_times = sorted(cmd_pub.values())
    span = (cmd_times[-1] - cmd_times[0]) / 1e9 if len(cmd_times) > 1 else float("nan")
    plant_span = (state_pub[steps[-1]] - state_pub[steps[0]]) / 1e9 if len(steps) > 1 else float("nan")
    missed_steps, missed_commands = int(plant.get("missed_steps", 0)), int(plant.get("missed_commands", 0))

    def pct(a: np.ndarray, q: float) -> float | None:
        return float(np.percentile(a, q)) if a.size else None

    return {
        "nominal_hz": 1.0 / dt,
        "plant_states": len(steps),
        "plant_states_per_s": (len(steps) - 1) / plant_span,
        "lag_at_end_ms": float(plant.get("lag_s", "nan")) * 1e3,
        "max_lag_ms": float(plant.get("max_lag_s", "nan")) * 1e3,
        "commands": len(cmd_pub),
        "controller_commands_per_s": (len(cmd_times) - 1) / span if len(cmd_times) > 1 else 0.0,
        "answered_share": len(cmd_pub) / max(1, len(steps)),
        "latency_p50_us": pct(lat, 50),
        "latency_p99_us": pct(lat, 99),
        "latency_p999_us": pct(lat, 99.9),
        "latency_max_us": float(lat.max()) if lat.size else None,
        "boundary_latency_max_us": float(boundary.max()) if boundary.size else None,
        "missed_steps": missed_steps,
        "missed_commands": missed_commands,
        "deadline_misses": missed_steps + missed_commands,
        "deadline_miss_share": (missed_steps + missed_commands) / max(1, len(steps) - 1),
        "work": work,
        "all_recorded": _all_recorded(summary),
        "duration_s": duration_s,
    }


if __name__ == "__main__":
    print(json.dumps({"lockstep": compositions(repeats=1), "realtime": realtime()}, indent=2))
