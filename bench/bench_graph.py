"""The whole graph through the launcher: lockstep exchanges per second and realtime latency.

Lockstep: ``launch.py run`` of scenario paper1 (recording on); the rate is the plant's own count
of state -> command -> state exchanges over its wall time since state 0 (start-up and discovery
excluded), from its ``finished ...`` log line; the real-time factor is that rate times ``dt``.
Every run also checks ``messages_recorded == messages_published`` per topic (summary.json).

Realtime: the same with ``--mode realtime``; from the MCAP, using each message's publish time
(the DDS source timestamp, one clock for all processes): the controller's achieved command rate,
the state -> command latency (publish time of the command for step k minus that of state k), and
deadline misses: steps whose command was not published before the plant's next state (the plant
then held the previous command over that step).
"""

from __future__ import annotations

import json
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["lockstep", "realtime", "step_of_cdr"]

ROOT = Path(__file__).resolve().parent.parent
_RATE = re.compile(r"finished after (\d+) steps .* in ([0-9.]+) s of wall time: (\d+) steps/s")


def _launch(out: Path, *args: str) -> dict:
    cmd = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper1", "--out", str(out),
           "--no-plots", "--quiet", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    if proc.returncode != 0:
        msg = f"launch.py failed ({proc.returncode}): {proc.stderr[-1500:]}{proc.stdout[-1500:]}"
        raise RuntimeError(msg)
    return json.loads((out / "summary.json").read_text())


def _all_recorded(summary: dict) -> bool:
    rec, pub = summary["messages_recorded"], summary["messages_published"]
    return all(rec.get(t, 0) == n for t, n in pub.items())


def lockstep(*, duration_s: float = 1.0, repeats: int = 3, dt: float = 1e-4) -> dict:
    """Median lockstep rate over ``repeats`` launcher runs of ``duration_s`` simulated seconds."""
    rates, runs = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            summary = _launch(out, "--duration", str(duration_s))
            m = _RATE.search((out / "logs" / "segway_sim.log").read_text(errors="replace"))
            if m is None:
                msg = "segway_sim did not report its rate"
                raise RuntimeError(msg)
            rate = float(m.group(3))
            rates.append(rate)
            runs.append({"steps": int(m.group(1)), "wall_s": float(m.group(2)), "steps_per_s": rate,
                         "all_recorded": _all_recorded(summary),
                         "messages_recorded": sum(summary["messages_recorded"].values())})
    med = statistics.median(rates)
    return {"exchanges_per_s": med, "real_time_factor": med * dt, "runs": runs,
            "all_recorded": all(r["all_recorded"] for r in runs), "duration_s": duration_s}


def step_of_cdr(data: bytes) -> int:
    """``step`` of a SegwayState or VoltageCommand in little-endian CDR (both begin with a Header)."""
    n = int.from_bytes(data[12:16], "little")  # frame_id length (with its NUL), after the 8-byte stamp
    off = 4 + ((8 + 4 + n + 7) // 8) * 8  # uint64 step aligned to 8 after the encapsulation header
    return int.from_bytes(data[off:off + 8], "little")


def realtime(*, duration_s: float = 1.0, dt: float = 1e-4) -> dict:
    """Achieved rate, latency p50/p99 and deadline misses of one realtime run at ``dt``."""
    from mcap.reader import make_reader  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        summary = _launch(out, "--mode", "realtime", "--duration", str(duration_s),
                          "--set", f"segway_sim.dt={dt}")
        state_pub: dict[int, int] = {}
        cmd_pub: dict[int, int] = {}
        with open(out / "run.mcap", "rb") as f:
            for _s, channel, msg in make_reader(f).iter_messages(topics=["/segway/state", "/segway/voltage"]):
                target = state_pub if channel.topic == "/segway/state" else cmd_pub
                target.setdefault(step_of_cdr(msg.data), msg.publish_time)
    steps = sorted(state_pub)
    lat = np.array([cmd_pub[k] - state_pub[k] for k in steps if k in cmd_pub], dtype=np.float64) / 1e3
    misses = sum(1 for k in steps[:-1] if k not in cmd_pub or cmd_pub[k] > state_pub.get(k + 1, cmd_pub[k]))
    cmd_times = sorted(cmd_pub.values())
    span = (cmd_times[-1] - cmd_times[0]) / 1e9 if len(cmd_times) > 1 else float("nan")
    plant_span = (state_pub[steps[-1]] - state_pub[steps[0]]) / 1e9 if len(steps) > 1 else float("nan")
    return {
        "nominal_hz": 1.0 / dt,
        "plant_states": len(steps),
        "plant_states_per_s": (len(steps) - 1) / plant_span,
        "commands": len(cmd_pub),
        "controller_commands_per_s": (len(cmd_times) - 1) / span if len(cmd_times) > 1 else 0.0,
        "answered_share": len(cmd_pub) / max(1, len(steps)),
        "latency_p50_us": float(np.percentile(lat, 50)) if lat.size else None,
        "latency_p99_us": float(np.percentile(lat, 99)) if lat.size else None,
        "deadline_misses": misses,
        "deadline_miss_share": misses / max(1, len(steps) - 1),
        "all_recorded": _all_recorded(summary),
    }


if __name__ == "__main__":
    print(json.dumps({"lockstep": lockstep(repeats=1), "realtime": realtime()}, indent=2))
