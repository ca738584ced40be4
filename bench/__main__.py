"""``make bench``: every benchmark of the stack in one run, a table, and bench/results.json.

Solvers (QP, MPC) and the plant's integration in this process; the recorder and the whole graph
(lockstep and realtime, through the launcher, and with the live view) as separate processes.
Takes about 8-9 minutes on the 2-core machines; progress goes to stdout. Numbers on a shared
machine are noisy: the machine and its load are recorded with them.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results.json"


def _say(text: str) -> None:
    print(f"[bench] {text}", flush=True)


def _machine() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": model, "python": platform.python_version(),
            "loadavg_start": os.getloadavg()}


def main() -> int:
    from bench import (  # noqa: PLC0415
        bench_graph, bench_kernels, bench_live, bench_mpc, bench_qp, bench_recorder, bench_sim, bench_sweep,
        bench_tools,
    )

    t0 = time.monotonic()
    res: dict = {"machine": _machine()}
    steps = (
        ("qp", "QP solve: closed form / OSQP / cvxpy", bench_qp.run),
        ("mpc", "MPC solve: parametrised vs naive rebuild", bench_mpc.run),
        ("sim", "plant RK4 integration", lambda: {"rk4_steps_per_s": bench_sim.core_steps_per_s()}),
        ("kernels", "the nodes' kernels per call from Python, plain / compiled, and loading them", bench_kernels.run),
        ("sweep", "single-process loop compiled / Python (paper1, 5 s), and launch.py sweep --n 50", bench_sweep.run),
        ("recorder", "recorder throughput, and its bag writers per message (old and new, interleaved)",
         bench_recorder.run),
        ("lockstep", "lockstep through the launcher, composed (5 s sim) / isolated (1 s) / bare ping-pong, "
                     "3 interleaved repeats, recording on", bench_graph.compositions),
        ("realtime", "realtime at 10 kHz through the launcher, composed (5 s)", bench_graph.realtime),
        ("realtime_isolated", "realtime at 10 kHz through the launcher, isolated (1 s)",
         lambda: bench_graph.realtime(duration_s=1.0, options=("--isolated",))),
        ("demo", "the demo's command (paper1, 5 s, plots)", bench_graph.demo),
        ("live", "the live view (--foxglove): per message, and the composed loop with and without it and a "
                 "client, 3 interleaved repeats", bench_live.run),
        ("tools", "an outside slow reliable subscriber on the composed loop, 3 interleaved repeats", bench_tools.run),
    )
    for key, title, fn in steps:
        _say(f"{title} ...")
        t = time.monotonic()
        res[key] = fn()
        _say(f"  done in {time.monotonic() - t:.0f} s")
    res["machine"]["loadavg_end"] = os.getloadavg()
    res["total_s"] = time.monotonic() - t0
    RESULTS.write_text(json.dumps(res, indent=2) + "\n")
    print(table(res))
    _say(f"wrote {RESULTS} ({res['total_s']:.0f} s)")
    return 0


def _writers_row(w: dict) -> str:
    """The old and the new bag writer side by side (bench.bench_recorder.writers)."""
    old, new = w["python_mcap"], w["foxglove_sdk_inline"]
    return (f"pure-Python mcap {old['wall_us']:.2f} us, foxglove-sdk {new['wall_us']:.2f} us "
            f"({new['python_over_this']:.1f}x); zstd thread: {w['foxglove_sdk_1_thread']['wall_us']:.2f} us")


def table(r: dict) -> str:
    """The readable summary of a results mapping."""
    q, m, ls, rt, rec = r["qp"], r["mpc"], r["lockstep"], r["realtime"], r["recorder"]
    rti, co, iso = r["realtime_isolated"], r["lockstep"]["composed"], r["lockstep"]["isolated"]
    rows = [
        ("QP closed form", f"median {q['closed_form_median_us']:.2f} us, p99 {q['closed_form_p99_us']:.2f} us"),
        ("QP OSQP", f"median {q['osqp_median_us']:.1f} us, p99 {q['osqp_p99_us']:.1f} us"),
        ("QP cvxpy (Clarabel)", f"median {q['cvxpy_median_us']:.0f} us, p99 {q['cvxpy_p99_us']:.0f} us"),
        ("MPC clarabel (parametrised)", f"p50 {m['clarabel']['p50_ms']:.2f} ms, p99 {m['clarabel']['p99_ms']:.2f} ms"),
        ("MPC cvxpy DPP", f"p50 {m['cvxpy']['p50_ms']:.2f} ms, p99 {m['cvxpy']['p99_ms']:.2f} ms"),
        ("MPC naive rebuild (cvxpy)", f"p50 {m['naive_cvxpy']['p50_ms']:.1f} ms, p99 {m['naive_cvxpy']['p99_ms']:.1f} ms"
                                      f" ({m['naive_cvxpy_over_clarabel_p50']:.0f}x clarabel)"),
        ("plant RK4", f"{r['sim']['rk4_steps_per_s']:,.0f} steps/s"),
        *kernel_rows(r["kernels"]),
        ("one run of paper1, 5 s, one process", f"compiled {r['sweep']['loop']['compiled_run_s']:.3f} s, Python "
                                                 f"{r['sweep']['loop']['python_run_s']:.3f} s "
                                                 f"({r['sweep']['loop']['python_over_compiled']:.1f}x)"),
        ("launch.py sweep --n 50 (100 runs)", f"{r['sweep']['sweep']['wall_s']:.1f} s, "
                                              f"{r['sweep']['sweep']['runs_per_s']:.1f} runs/s, start-up included"),
        ("recorder", f"{rec['recorded_per_s']:,.0f} msg/s ({rec['recorded']}/{rec['published']} kept)"),
        ("recorder's bag writer, per message", _writers_row(rec["writers"])),
        ("lockstep composed, recorded", f"{co['exchanges_per_s']:,.0f} exchanges/s, real-time factor "
                                        f"{co['real_time_factor']:.2f} (goal 3.0), all recorded: {co['all_recorded']}"),
        ("lockstep isolated, recorded", f"{iso['exchanges_per_s']:,.0f} exchanges/s, real-time factor "
                                        f"{iso['real_time_factor']:.3f}, all recorded: {iso['all_recorded']}"),
        ("bare ping-pong, 2 processes", f"{ls['pingpong_round_trips_per_s']:,.0f} round trips/s; isolated graph "
                                        f"{100 * ls['isolated_over_pingpong']:.0f} % of it; composed "
                                        f"{ls['composed_over_isolated']:.1f}x isolated"),
        ("realtime 10 kHz composed: plant", f"{rt['plant_states_per_s']:,.0f} states/s (goal >= 9,990), controller "
                                            f"{rt['controller_commands_per_s']:,.0f} commands/s; behind the wall clock "
                                            f"{rt['lag_at_end_ms']:.2f} ms at the end (goal <= 1 ms), "
                                            f"{rt['max_lag_ms']:.2f} ms at worst"),
        ("realtime composed latency", f"p50 {rt['latency_p50_us']:,.0f} us, p99 {rt['latency_p99_us']:,.0f} us, "
                                      f"p99.9 {rt['latency_p999_us']:,.0f} us (goals 100 / 250 us), boundary steps "
                                      f"at most {rt['boundary_latency_max_us']:,.0f} us"),
        ("realtime composed step work", work_text(rt["work"])),
        ("realtime composed deadline misses", f"{rt['missed_steps']} steps taken after their period and "
                                              f"{rt['missed_commands']} without their command, of "
                                              f"{rt['plant_states'] - 1} ({100 * rt['deadline_miss_share']:.2f} %)"),
        ("realtime 10 kHz isolated", f"{rti['plant_states_per_s']:,.0f} states/s, p99 latency "
                                     f"{rti['latency_p99_us']:,.0f} us, misses {100 * rti['deadline_miss_share']:.1f} %"),
        ("make demo's command", f"{r['demo']['wall_s']:.1f} s of wall time for {r['demo']['sim_time_s']:g} s "
                                "simulated, plots included (goal <= 8 s)"),
        *live_rows(r["live"]),
        ("lockstep composed, slow outside tool", f"{r['tools']['exchanges_per_s']['slow tool']:,.0f} against "
                                                 f"{r['tools']['exchanges_per_s']['without']:,.0f} exchanges/s "
                                                 f"(x{r['tools']['slow_tool_over_without']:.2f}; per repeat "
                                                 + ", ".join(f"{x:.2f}" for x in r["tools"]["ratios_per_repeat"])
                                                 + f"), all recorded: {r['tools']['all_recorded']}"),
    ]
    mach = r["machine"]
    head = (f"machine: {mach['nproc']} x {mach['cpu']}, Python {mach['python']}, load "
            f"{mach['loadavg_start'][0]:.2f} -> {mach['loadavg_end'][0]:.2f}")
    w = max(len(a) for a, _ in rows)
    return "\n".join([head, *(f"  {a:<{w}}  {b}" for a, b in rows)])


def work_text(work: dict | None) -> str:
    """The step loop's work per step (its own log line), or why there is none."""
    if not work:
        return "not reported (the plant's process has no step loop)"
    return (f"p50 {work['p50_us']} us, p99 {work['p99_us']} us (goal <= 40 us), p99.9 {work['p999_us']} us, "
            f"max {work['max_us']} us over {work['steps']:,} steps")


def kernel_rows(k: dict) -> list[tuple[str, str]]:
    """The kernels' rows: per call from Python, plain against compiled (medians), and their start-up."""
    rows = [(name, f"Python {v['python_us']:.2f} us, compiled {v['compiled_us']:.2f} us "
                   f"(x{v['python_over_compiled']:.1f})") for name, v in k["per_call"].items() if "python_us" in v]
    s = k["startup"]
    if s:
        rows.append(("kernels' start-up, per process", f"import numba {s['import_numba_s']:.2f} s + load RK4 "
                     f"{s['load_rk4_s']:.2f} s, the control steps {s['load_controller_s']:.2f} s, the period "
                     f"{s['load_advance_s']:.2f} s"))
    return rows


def live_rows(live: dict) -> list[tuple[str, str]]:
    """The live view's rows: the cost of one offered message, and the loop's rate side by side."""
    pm = live["per_message"]
    rows = [(f"live view, per message ({label})", ", ".join(
        f"{viewer} {v['us_per_offer']:.2f} us" for viewer, v in pm[key].items()))
        for key, label in (("rate_100", "100 per topic and second"), ("every_message", "every message"))]
    for mode, key, unit in (("lockstep", "exchanges_per_s", "exchanges/s"), ("realtime", "plant_states_per_s", "states/s")):
        rows.append((f"{mode} composed, --foxglove", "; ".join(
            f"{name} {v[key]:,.0f} {unit} (x{v['over_without']:.2f})" for name, v in live["graph"][mode].items())))
    rows.append(("realtime --foxglove, deadline misses", "; ".join(
        f"{name} {v['deadline_misses']}" for name, v in live["graph"]["realtime"].items())))
    return rows


if __name__ == "__main__":
    sys.exit(main())
