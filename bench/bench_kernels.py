"""Per-call cost from Python of the nodes' kernels, plain against compiled, and what loading them costs.

Run: ``.venv/bin/python bench/bench_kernels.py`` (prints a table, then JSON). What a 10 kHz node pays per
step: :meth:`LowLevelController.step` with the arguments the controller node hands it (the state as a
tuple of floats, the plan's ``z_target`` and ``z_reset`` as the message's float64 arrays, ``u_m`` and
``t_s`` floats) on each barrier reference, and :func:`segway_sim.integrator.rk4_step` as the plant node
calls it; each plain (``compiled=False``, :func:`fxts_kernels.segway.rk4_step`) and compiled, interleaved
repeat by repeat in this process so that the machine's noise falls on both alike; medians of the
repeats. Start-up: fresh interpreters that import numba and load the cached kernels (:mod:`fxts_kernels.jit`),
as every node process and every sweep worker does, after the imports they make anyway (numpy, scipy).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from fxts_controller.controller import ControllerSettings, LowLevelController
from fxts_kernels import jit, segway
from segway_sim.integrator import rk4_step

__all__ = ["per_call", "run", "startup"]

X = (-1.0, 0.01, 0.1, 0.3)
Z_TARGET = np.array([-0.9, 0.1, 0.05, 0.0])
Z_RESET = np.array([-1.001, 0.0, 0.1, 0.3])


def _calls(compiled: bool) -> dict[str, Callable[[], Any]]:
    out: dict[str, Callable[[], Any]] = {}
    for ref in ("target", "moving"):
        step = LowLevelController(ControllerSettings(reference=ref), compiled=compiled).step
        out[f"LowLevelController.step, reference={ref}"] = lambda step=step: step(X, Z_TARGET, 1.0, Z_RESET, 0.05)
    rk4 = rk4_step if compiled else segway.rk4_step
    out["rk4_step"] = lambda: rk4(X, 1.0, 1e-4)
    return out


def per_call(*, calls: int = 20_000, repeats: int = 9) -> dict[str, dict[str, float]]:
    """Median per-call time (us) of each kernel plain and compiled, and the ratio."""
    if not jit.available():
        return {"skipped": {"reason": 1.0}}
    plain, fast = _calls(False), _calls(True)
    times: dict[tuple[str, bool], list[float]] = {}
    for _ in range(repeats):
        for compiled, table in ((False, plain), (True, fast)):
            for name, fn in table.items():
                t = time.perf_counter()
                for _ in range(calls):
                    fn()
                times.setdefault((name, compiled), []).append((time.perf_counter() - t) / calls * 1e6)
    out = {}
    for name in plain:
        p, c = statistics.median(times[(name, False)]), statistics.median(times[(name, True)])
        out[name] = {"python_us": p, "compiled_us": c, "python_over_compiled": p / c}
    return out


_STARTUP = """
import json, time
t0 = time.perf_counter()
import numpy, scipy.linalg  # what the stack imports anyway (the model, the planner)
t1 = time.perf_counter()
import numba
t2 = time.perf_counter()
from fxts_kernels import jit, segway
jit.compiled(segway.rk4_step)
t3 = time.perf_counter()
jit.compiled(segway.control_target); jit.compiled(segway.control_moving)
t4 = time.perf_counter()
jit.compiled(segway.advance)
t5 = time.perf_counter()
print(json.dumps({"numpy_scipy_s": t1 - t0, "import_numba_s": t2 - t1, "load_rk4_s": t3 - t2,
                  "load_controller_s": t4 - t3, "load_advance_s": t5 - t4}))
"""


def startup(*, repeats: int = 5) -> dict[str, float]:
    """Medians over fresh interpreters: ``import numba``, then loading the cached kernels (the plant's
    RK4 first: it also sets up numba's target; then the controller's two steps; then the loop's period)."""
    if not jit.available():
        return {}
    subprocess.run([sys.executable, "-c", _STARTUP], check=True, capture_output=True)  # the cache, warm
    runs = [json.loads(subprocess.run([sys.executable, "-c", _STARTUP], check=True, capture_output=True,
                                      text=True).stdout) for _ in range(repeats)]
    out = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    out["numba_and_kernels_s"] = sum(out[k] for k in ("import_numba_s", "load_rk4_s", "load_controller_s",
                                                       "load_advance_s"))
    return out


def run() -> dict[str, Any]:
    return {"per_call": per_call(), "startup": startup(), "cache_dir": str(jit.cache_dir()) if jit.available() else ""}


def table(r: dict[str, Any]) -> str:
    """The readable lines of :func:`run`'s result."""
    lines = [f"  {name:<42} Python {v['python_us']:6.2f} us   compiled {v['compiled_us']:6.2f} us   "
             f"x{v['python_over_compiled']:.1f}" for name, v in r["per_call"].items() if "python_us" in v]
    s = r["startup"]
    if s:
        lines.append(f"  start-up: import numba {s['import_numba_s']:.2f} s, load RK4 {s['load_rk4_s']:.2f} s, "
                     f"the controller's steps {s['load_controller_s']:.2f} s, the loop's period "
                     f"{s['load_advance_s']:.2f} s (after numpy and scipy, {s['numpy_scipy_s']:.2f} s)")
    return "\n".join(lines)


if __name__ == "__main__":
    result = run()
    print(table(result))
    print(json.dumps(result, indent=2))
