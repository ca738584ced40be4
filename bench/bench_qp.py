"""Per-call time of the low-level QP: closed form, OSQP and cvxpy (Clarabel) on the same instances.

Run: ``PYTHONPATH=src/segway_sim:src/fxts_controller python bench/bench_qp.py``.
"""

from __future__ import annotations

import math
import random
import statistics
import time
import warnings

import cvxpy as cp

from fxts_controller.fxt_qp import solve_closed_form
from fxts_controller.osqp_solver import OsqpQpSolver

N = 2000


def _instances(n: int, seed: int = 1) -> list[tuple[float, ...]]:
    """Controller-like instances: |h| <= 0.18, L_g h ~ N(0, 1), |u_m| <= 15 V, u_max = 25 V."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        h = rng.uniform(-0.18, 0.01)
        a = rng.gauss(0.0, 1.0)
        u_m = rng.uniform(-15.0, 15.0)
        v = max(-h, 0.0)
        b = 36.28 * (v**1.5 + v**0.5) + rng.gauss(0.0, 5.0)
        out.append((a, abs(h), b, -25.0 - u_m, 25.0 - u_m, math.inf, 1.0, 10.0))
    return out


def _percentiles(times_s: list[float]) -> tuple[float, float]:
    us = sorted(t * 1e6 for t in times_s)
    return statistics.median(us), us[min(len(us) - 1, int(0.99 * len(us)))]


def _time_each(fn, instances) -> list[float]:
    perf = time.perf_counter
    out = []
    for inst in instances:
        t0 = perf()
        fn(*inst)
        out.append(perf() - t0)
    return out


def run() -> dict[str, float]:
    """Median and p99 (us) per solver, and the OSQP / closed-form ratio of medians."""
    inst = _instances(N)
    # Closed form: repeat each call to beat the timer's resolution (~0.1 us).
    reps = 50
    perf = time.perf_counter
    cf = []
    for i in inst:
        t0 = perf()
        for _ in range(reps):
            solve_closed_form(*i)
        cf.append((perf() - t0) / reps)
    osqp_solver = OsqpQpSolver()
    osqp_times = _time_each(osqp_solver.solve, inst)
    u, s = cp.Variable(), cp.Variable()
    par = {k: cp.Parameter() for k in ("a", "e", "b", "lo", "hi", "q")}
    prob = cp.Problem(
        cp.Minimize(0.5 * cp.square(u) + 0.5 * cp.square(s) + par["q"] * s),
        [u >= par["lo"], u <= par["hi"], s >= 0, par["a"] * u + par["e"] * s >= par["b"]],
    )

    def cvx(a, e, b, lo, hi, s_hi, w, q):
        for k, val in zip(("a", "e", "b", "lo", "hi", "q"), (a, e, b, lo, hi, q), strict=True):
            par[k].value = val
        prob.solve(solver=cp.CLARABEL)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cvx_times = _time_each(cvx, inst)
    res: dict[str, float] = {}
    for name, t in (("closed_form", cf), ("osqp", osqp_times), ("cvxpy", cvx_times)):
        res[f"{name}_median_us"], res[f"{name}_p99_us"] = _percentiles(t)
    res["ratio_osqp_over_closed_form"] = res["osqp_median_us"] / res["closed_form_median_us"]
    return res


if __name__ == "__main__":
    for key, val in run().items():
        print(f"{key:32s} {val:10.2f}")
