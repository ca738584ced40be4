"""The per-period accumulator's cost per step, as a 10 kHz node pays it, and the summary of a bag.

``python -m bench.bench_period_stats [RUN_DIR]``: the calls ``on_state`` and ``on_status`` of
:class:`fxts_analysis.period_stats.PeriodAccumulator` on a real trajectory (paper1 from the
single-process loop, 5 s, replayed to fill 60 s: 600,000 steps, 300 periods), amortised over
the run (the boundary reductions included), three repeats, in CPU time of this process (on a
shared machine wall time also counts the other processes' turns); with ``RUN_DIR`` (a ``launch.py run``
directory) also the summary of its ``run.mcap``: the bulk path (:func:`fxts_analysis.summary.summarize`)
and the old reader (rosbags message by message, :func:`fxts_analysis.summary.load_run_rosbags`).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

SECONDS = 60.0


def _trajectory() -> tuple[object, dict]:
    from fxts_analysis.closed_loop import run_closed_loop  # noqa: PLC0415
    from fxts_analysis.sweep import loop_settings  # noqa: PLC0415

    s = loop_settings("paper1", duration_s=5.0)
    r = run_closed_loop(s)
    return s, {"x": r.x, "h": r.h, "slack": r.slack, "u": r.u, "u_l": r.u_l, "qp": r.qp_status, "plans": r.plans}


def per_step(repeats: int = 3) -> dict:
    """Microseconds per step of ``on_state`` + ``on_status`` (and each alone), amortised."""
    from fxts_analysis.guarantee import Premises  # noqa: PLC0415
    from fxts_analysis.period_stats import PeriodAccumulator  # noqa: PLC0415
    from fxts_analysis.scenarios import load  # noqa: PLC0415

    settings, tr = _trajectory()
    numbers = load("paper1").numbers()
    premises = Premises.from_settings(settings.controller)
    n_loop = len(tr["u"])
    steps = round(SECONDS / numbers.dt_s)
    n = round(numbers.period_s / numbers.dt_s)
    dt_ns = round(numbers.dt_s * 1e9)
    k_of = np.arange(steps) % n_loop
    xs = [tuple(float(v) for v in tr["x"][k]) for k in range(n_loop)]
    st = [(float(tr["h"][k]), float(tr["slack"][k]), float(tr["u_l"][k]), float(tr["u"][k] - tr["u_l"][k]),
           float(tr["u"][k]), int(tr["qp"][k])) for k in range(n_loop)]
    plans = tr["plans"]
    out: dict[str, list[float]] = {"state_and_status_us": [], "state_us": [], "status_us": []}
    for _ in range(repeats):
        for kind in ("state_and_status_us", "state_us", "status_us"):
            acc = PeriodAccumulator(numbers, premises)
            on_state, on_status, on_ref = acc.on_state, acc.on_status, acc.on_reference
            do_state, do_status = kind != "status_us", kind != "state_us"
            t0 = time.process_time()
            for k in range(steps):
                j = int(k_of[k])
                if k % n == 0:
                    p = plans[(k // n) % len(plans)]
                    on_ref(k // n, k * dt_ns, p.z_reset, p.z_target, p.u_m, p.feasible, p.status)
                if do_state:
                    p0, v0, th0, om0 = xs[j]
                    on_state(k, k * dt_ns, p0, v0, th0, om0)
                if do_status:
                    h, sl, ul, um, u, q = st[j]
                    on_status(k, k * dt_ns, h, sl, ul, um, u, q, mode=0, solve_time_s=5e-6)
            acc.finish()
            out[kind].append((time.process_time() - t0) / steps * 1e6)
    # What an empty method call with the same arguments costs here: the floor of any Python callback,
    # and a yardstick for a loaded machine (numbers scale with it).
    class _Empty:
        def on_state(self, step: int, t_ns: int, p: float, v: float, theta: float, omega: float) -> None:
            return None

    empty = _Empty().on_state
    t0 = time.process_time()
    for k in range(steps):
        empty(k, k * dt_ns, 0.1, 0.2, 0.3, 0.4)
    empty_us = (time.process_time() - t0) / steps * 1e6
    # The loop itself (the trajectory lookups above, without the accumulator), to subtract.
    t0 = time.process_time()
    for k in range(steps):
        j = int(k_of[k])
        p0, v0, th0, om0 = xs[j]
        h, sl, ul, um, u, q = st[j]
    bare = (time.process_time() - t0) / steps * 1e6
    res = {k: {"median": statistics.median(v), "min": min(v), "runs": v} for k, v in out.items()}
    res["loop_overhead_us"] = bare
    res["empty_call_us"] = empty_us
    res["steps"] = steps
    return res


def summary_times(run_dir: Path) -> dict:
    """Wall seconds of the summary of ``run_dir/run.mcap``: the bulk path and the old reader."""
    from fxts_analysis import outputs, scenarios, summary  # noqa: PLC0415

    bag = run_dir / "run.mcap"
    numbers = scenarios.load(str(run_dir / "params.yaml")).numbers()
    t0 = time.perf_counter()
    outputs.summary_of_run(bag, run_dir, numbers, wall_time_s=None, aborted=None, composition=None)
    new = time.perf_counter() - t0
    t0 = time.perf_counter()
    summary.load_run_rosbags(bag)
    old = time.perf_counter() - t0
    return {"bag_mb": bag.stat().st_size / 1e6, "summary_new_s": new, "old_reader_load_run_s": old}


def run(run_dir: Path | None = None) -> dict:
    res = {"per_step": per_step()}
    if run_dir is not None:
        res["summary"] = summary_times(run_dir)
    return res


if __name__ == "__main__":
    result = run(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
    print(json.dumps(result, indent=2))
