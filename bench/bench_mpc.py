"""Solve-time benchmark of the MPC planner: both backends against a rebuild-per-solve cvxpy model.

Run: ``PYTHONPATH=src/segway_sim:src/fxts_planner python bench/bench_mpc.py``.
Times are wall-clock per call of ``MpcPlanner.solve`` (or per build + solve for the naive one),
over the same varied start states, on Segway's linearisation with the paper's scenario 1.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
from fxts_planner.mpc import MpcPlanner, MpcSettings
from fxts_planner.status import OPTIMAL
from segway_sim.model import linearization, zoh

__all__ = ["run"]


def _states(count: int, seed: int = 0) -> list[np.ndarray]:
    # Around the origin, wide enough to make the boxes and the rate cones active for some.
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, 4) * np.array([3.0, 0.5, 0.2, 0.6]) for _ in range(count)]


def _naive_solve(s: MpcSettings, abar: np.ndarray, bbar: np.ndarray, x: np.ndarray) -> float:
    """Build the whole cvxpy problem with ``x`` as a constant and solve it (no reuse)."""
    n_steps = s.horizon
    z = cp.Variable((n_steps + 1, 4))
    v = cp.Variable(n_steps)
    cost = (
        cp.sum_squares(z[:-1] @ np.diag(np.sqrt(s.q_diag)))
        + s.r * cp.sum_squares(v)
        + cp.sum_squares(cp.multiply(np.sqrt(s.qf_diag), z[-1]))
    )
    cons = [
        z[1:] == z[:-1] @ abar.T + cp.reshape(v, (n_steps, 1), order="C") @ bbar.reshape(1, 4),
        cp.norm(z[1:] - z[:-1], 2, axis=1) <= s.d - s.c,
        cp.abs(z) <= np.tile(s.box, (n_steps + 1, 1)),
        cp.abs(v) <= s.um_max,
        cp.norm(z[0] - x, 2) <= s.c,
        z[-1] == 0,
    ]
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


def _naive_loop_solve(s: MpcSettings, abar: np.ndarray, bbar: np.ndarray, x: np.ndarray) -> float:
    """The same problem written one stage at a time (how it is often first written), rebuilt."""
    n_steps = s.horizon
    z = [cp.Variable(4) for _ in range(n_steps + 1)]
    v = [cp.Variable() for _ in range(n_steps)]
    q, qf = np.diag(s.q_diag), np.diag(s.qf_diag)
    cost = sum(cp.quad_form(z[k], q) + s.r * cp.square(v[k]) for k in range(n_steps)) + cp.quad_form(z[-1], qf)
    cons = [cp.norm(z[0] - x) <= s.c, z[-1] == 0]
    for k in range(n_steps):
        cons += [
            z[k + 1] == abar @ z[k] + bbar * v[k],
            cp.norm(z[k + 1] - z[k]) <= s.d - s.c,
            cp.abs(v[k]) <= s.um_max,
        ]
    cons += [cp.abs(zk) <= s.box for zk in z]
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


def _stats(times_s: list[float]) -> dict[str, float]:
    ms = np.asarray(times_s) * 1e3
    return {"p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99)), "samples": len(ms)}


def run(samples: int = 300, naive_samples: int = 20) -> dict[str, dict[str, float] | float]:
    """Return p50/p99 solve times (ms) per backend and the naive/parametrised ratios.

    ``naive_cvxpy`` is the parametrised model's own (vectorised) formulation rebuilt per solve;
    ``naive_loop_cvxpy`` the same problem written stage by stage, rebuilt per solve.
    """
    a, b = linearization()
    states = _states(samples)
    out: dict[str, dict[str, float] | float] = {}
    for backend in ("clarabel", "cvxpy"):
        planner = MpcPlanner(MpcSettings(backend=backend), a, b)
        for x in states[:10]:  # warm caches
            planner.solve(x)
        times, optimal = [], 0
        for x in states:
            t0 = time.perf_counter()
            plan = planner.solve(x)
            times.append(time.perf_counter() - t0)
            optimal += plan.status == OPTIMAL
        out[backend] = {**_stats(times), "optimal_share": optimal / len(states)}
    s = MpcSettings()
    abar, bbar = zoh(a, b, s.period_s)
    for name, naive_solve in (("naive_cvxpy", _naive_solve), ("naive_loop_cvxpy", _naive_loop_solve)):
        naive = []
        for x in states[:naive_samples]:
            t0 = time.perf_counter()
            naive_solve(s, abar, bbar, x)
            naive.append(time.perf_counter() - t0)
        out[name] = _stats(naive)
    for backend in ("clarabel", "cvxpy"):
        for name in ("naive_cvxpy", "naive_loop_cvxpy"):
            out[f"{name}_over_{backend}_p50"] = out[name]["p50_ms"] / out[backend]["p50_ms"]  # type: ignore[index]
    return out


if __name__ == "__main__":
    for key, value in run().items():
        if isinstance(value, dict):
            print(f"{key:>16}: " + ", ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in value.items()))
        else:
            print(f"{key:>16}: {value:.1f}x")
