"""Benchmark of the single-process loop and the sweep: one run compiled against Python, and a sweep.

Run: ``.venv/bin/python bench/bench_sweep.py`` (prints JSON). The loop runs in this process,
compiled and Python interleaved repeat by repeat so that the machine's noise falls on both alike;
the sweep is ``launch.py sweep`` as a user runs it (a local Dask cluster of two workers).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import loop_settings

__all__ = ["loop", "run", "sweep"]

ROOT = Path(__file__).resolve().parents[1]


def loop(*, repeats: int = 3) -> dict[str, float]:
    """Median wall time of one 5 s run of scenario 1 (50,000 steps, 26 plans), compiled and in Python."""
    s = loop_settings("paper1")
    run_closed_loop(s, compiled=True)  # the compile (or the cache's load) is not the loop's cost
    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(repeats):
        for compiled in (True, False):
            t = time.perf_counter()
            run_closed_loop(s, compiled=compiled)
            times[compiled].append(time.perf_counter() - t)
    compiled_s, python_s = statistics.median(times[True]), statistics.median(times[False])
    return {"compiled_run_s": compiled_s, "python_run_s": python_s, "python_over_compiled": python_s / compiled_s}


def sweep(*, n: int = 50) -> dict[str, float]:
    """Wall time of ``launch.py sweep --n N`` (both modes, 25 periods, two local workers), start-up included."""
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        cp = subprocess.run([sys.executable, str(ROOT / "launch.py"), "sweep", "--n", str(n), "--workers", "2",
                             "--out", tmp], cwd=ROOT, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
    if cp.returncode != 0:
        msg = f"the sweep failed: {cp.stderr.strip().splitlines()[-1] if cp.stderr.strip() else cp.returncode}"
        raise RuntimeError(msg)
    return {"runs": 2 * n, "wall_s": wall, "runs_per_s": 2 * n / wall}


def run() -> dict[str, dict[str, float]]:
    return {"loop": loop(), "sweep": sweep()}


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
