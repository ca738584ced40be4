"""Closed-form QP solver against OSQP, cvxpy (Clarabel) and the KKT conditions.

10,000 random instances mix active input bounds (|u_m| up to 30 V against u_max = 25 V),
h >= 0 and h < 0 (e = |h|, sometimes 0), a = L_g h = 0, bounded and unbounded slack, and
infeasible right-hand sides.
"""

from __future__ import annotations

import math
import random

import cvxpy as cp
import pytest

from fxts_controller.fxt_qp import max_constraint_value, solve_closed_form
from fxts_controller.osqp_solver import OsqpQpSolver
from fxts_controller.status import FALLBACK, RELAXED, SOLVED

N_INSTANCES = 10_000
TOL = 1e-6
TOL_IPM = 1e-4


def _instances(n: int, seed: int) -> list[tuple[float, ...]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        a = 0.0 if rng.random() < 0.1 else rng.gauss(0.0, 2.0)
        e = 0.0 if rng.random() < 0.1 else abs(rng.gauss(0.0, 0.1))
        u_m = rng.uniform(-30.0, 30.0)
        u_lo, u_hi = -25.0 - u_m, 25.0 - u_m
        r = rng.random()
        s_hi = math.inf if r < 0.5 else (0.0 if r < 0.55 else rng.uniform(0.0, 80.0))
        w = rng.uniform(0.1, 10.0)
        q = 0.0 if rng.random() < 0.1 else rng.uniform(0.0, 10.0)
        b = rng.gauss(0.0, 20.0)
        if rng.random() < 0.05:  # push some just past the reachable maximum
            top = max_constraint_value(a, e, u_lo, u_hi, s_hi)
            if math.isfinite(top):
                b = top + rng.uniform(1e-3, 5.0)
        out.append((a, e, b, u_lo, u_hi, s_hi, w, q))
    return out


INSTANCES = _instances(N_INSTANCES, seed=20210608)


def _kkt_ok(sol, a, e, b, u_lo, u_hi, s_hi, w, q, tol=1e-7) -> bool:
    """Exist lam >= 0 and box multipliers >= 0 with stationarity and complementarity?"""
    u, s = sol.u, sol.s
    scale = 1.0 + abs(b) + abs(a * u) + abs(e * s)
    if not (u_lo - tol <= u <= u_hi + tol and -tol <= s <= s_hi + tol):
        return False
    g = a * u + e * s - b
    if g < -tol * scale:
        return False
    lo, hi = 0.0, (math.inf if abs(g) <= tol * scale else 0.0)
    # Each variable restricts lam: interior -> gradient = lam * coefficient; at a bound -> sign.
    for x, coef, grad, lb, ub in ((u, a, u, u_lo, u_hi), (s, e, w * s + q, 0.0, s_hi)):
        at_lb = abs(x - lb) <= tol * (1.0 + abs(lb))
        at_ub = ub < math.inf and abs(x - ub) <= tol * (1.0 + abs(ub))
        # need: grad - lam*coef >= 0 if at_lb only; <= 0 if at_ub only; = 0 if interior; any if both.
        if at_lb and at_ub:
            continue
        slack_tol = tol * (1.0 + abs(grad))
        if coef == 0.0:
            if (not at_lb and not at_ub and abs(grad) > slack_tol) or (at_lb and grad < -slack_tol) or (
                at_ub and grad > slack_tol
            ):
                return False
            continue
        t = grad / coef
        if not at_lb and not at_ub:
            lo, hi = max(lo, t - slack_tol / abs(coef)), min(hi, t + slack_tol / abs(coef))
        elif (at_lb and coef > 0) or (at_ub and coef < 0):
            hi = min(hi, t + slack_tol / abs(coef))
        else:
            lo = max(lo, t - slack_tol / abs(coef))
    return lo <= hi * (1 + 1e-9) + 1e-9


def test_closed_form_satisfies_kkt_or_is_least_violating() -> None:
    n_feasible = n_relaxed = 0
    for inst in INSTANCES:
        a, e, b, u_lo, u_hi, s_hi, w, q = inst
        sol = solve_closed_form(*inst)
        top = max_constraint_value(a, e, u_lo, u_hi, s_hi)
        if b <= top:
            n_feasible += 1
            assert sol.status == SOLVED, inst
            assert _kkt_ok(sol, *inst), (inst, sol)
        else:
            n_relaxed += 1
            assert sol.status == RELAXED, inst
            assert a * sol.u + e * sol.s == pytest.approx(top, rel=1e-12, abs=1e-12), (inst, sol)
            u_star = min(max(0.0, u_lo), u_hi) if a == 0.0 else sol.u
            s_star = min(max(-q / w, 0.0), s_hi) if e == 0.0 else sol.s
            assert (sol.u, sol.s) == pytest.approx((u_star, s_star)), (inst, sol)
    assert n_relaxed > 300 and n_feasible > 8000


def test_closed_form_matches_osqp() -> None:
    solver = OsqpQpSolver()
    compared = fallbacks = 0
    worst = 0.0
    for inst in INSTANCES:
        cf = solve_closed_form(*inst)
        ref = solver.solve(*inst)
        if ref.status == FALLBACK:
            # OSQP did not reach 1e-9 (large multipliers when e = |h| is tiny); it must say so.
            assert math.isnan(ref.u) and math.isnan(ref.s)
            fallbacks += 1
            continue
        assert ref.status == cf.status, (inst, cf, ref)
        err = max(abs(cf.u - ref.u), abs(cf.s - ref.s) / max(1.0, abs(cf.s)))
        worst = max(worst, err)
        assert err <= TOL, (inst, cf, ref)
        compared += 1
    assert fallbacks <= 0.02 * N_INSTANCES, fallbacks
    assert compared >= 0.98 * N_INSTANCES


class _CvxpyQp:
    """The same QP as a parametrised (DPP) cvxpy problem, canonicalised once, solved by Clarabel."""

    def __init__(self, *, bounded_slack: bool) -> None:
        self.p = {k: cp.Parameter() for k in ("a", "e", "b", "u_lo", "u_hi", "s_hi")}
        self.p["w"] = cp.Parameter(nonneg=True)
        self.p["q"] = cp.Parameter()
        self.u = cp.Variable()
        self.s = cp.Variable()
        p = self.p
        cons = [self.u >= p["u_lo"], self.u <= p["u_hi"], self.s >= 0, p["a"] * self.u + p["e"] * self.s >= p["b"]]
        if bounded_slack:
            cons.append(self.s <= p["s_hi"])
        cost = 0.5 * cp.square(self.u) + 0.5 * p["w"] * cp.square(self.s) + p["q"] * self.s
        self.prob = cp.Problem(cp.Minimize(cost), cons)

    def solve(self, a, e, b, u_lo, u_hi, s_hi, w, q):
        for k, v in zip(("a", "e", "b", "u_lo", "u_hi", "w", "q"), (a, e, b, u_lo, u_hi, w, q), strict=True):
            self.p[k].value = v
        self.p["s_hi"].value = s_hi if math.isfinite(s_hi) else 0.0
        try:
            self.prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
        except cp.error.SolverError:
            return None
        if self.prob.status != cp.OPTIMAL:
            return None
        return float(self.u.value), float(self.s.value)


def test_closed_form_matches_cvxpy_clarabel() -> None:
    """Feasible instances only (at infeasible ones the solution set is a face of the box).

    An interior-point method stops short of weakly active bounds (measured: s = 1.4e-5 where the
    exact s is 0) and its accuracy is relative to the problem's scale, so points agree to
    ``TOL_IPM * max(1, ||(u*, sqrt(w) s*)||)`` and objective values to 1e-6 relative; the
    closed form's objective is never above Clarabel's (it is the exact minimum of the same QP).
    """
    solvers = {True: _CvxpyQp(bounded_slack=True), False: _CvxpyQp(bounded_slack=False)}
    compared = failed = 0
    # Every third instance: cvxpy's per-solve overhead (~1.2 ms) keeps the suite under 20 s.
    for inst in INSTANCES[::3]:
        a, e, b, u_lo, u_hi, s_hi, w, q = inst
        if b > max_constraint_value(a, e, u_lo, u_hi, s_hi):
            continue
        ref = solvers[math.isfinite(s_hi)].solve(*inst)
        if ref is None:
            failed += 1
            continue
        cf = solve_closed_form(*inst)
        scale = max(1.0, math.hypot(cf.u, math.sqrt(w) * cf.s))
        assert max(abs(cf.u - ref[0]), abs(cf.s - ref[1])) <= TOL_IPM * scale, (inst, cf, ref)
        j_cf = 0.5 * cf.u**2 + 0.5 * w * cf.s**2 + q * cf.s
        j_ref = 0.5 * ref[0] ** 2 + 0.5 * w * ref[1] ** 2 + q * ref[1]
        assert abs(j_cf - j_ref) <= TOL * (1.0 + abs(j_cf)), (inst, j_cf, j_ref)
        compared += 1
    assert failed <= 0.01 * compared and compared > 2500, (failed, compared)


@pytest.mark.parametrize(
    ("args", "expected", "status"),
    [
        # unconstrained minimum already feasible
        ((1.0, 0.1, -1.0, -25.0, 25.0, math.inf, 1.0, 10.0), (0.0, 0.0), SOLVED),
        # input only (a u >= b, slack expensive): u = b/a ... unless slack is cheaper
        ((2.0, 0.0, 4.0, -25.0, 25.0, math.inf, 1.0, 0.0), (2.0, 0.0), SOLVED),
        # L_g h = 0, h < 0: slack alone, s = b/e
        ((0.0, 0.5, 1.0, -25.0, 25.0, math.inf, 1.0, 0.0), (0.0, 2.0), SOLVED),
        # L_g h = 0 and h = 0 with b > 0: infeasible, least-violating is the cost minimum
        ((0.0, 0.0, 1.0, -25.0, 25.0, math.inf, 1.0, 3.0), (0.0, 0.0), RELAXED),
        # input saturated, slack bounded, infeasible: both at their maximising bounds
        ((1.0, 0.1, 100.0, -5.0, 5.0, 10.0, 1.0, 0.0), (5.0, 10.0), RELAXED),
        # u_m beyond u_max: u_l must pull back even with no barrier demand
        ((1.0, 0.0, -100.0, 2.0, 52.0, math.inf, 1.0, 0.0), (2.0, 0.0), SOLVED),
    ],
)
def test_closed_form_table(args, expected, status) -> None:
    sol = solve_closed_form(*args)
    assert (sol.u, sol.s) == pytest.approx(expected)
    assert sol.status == status
