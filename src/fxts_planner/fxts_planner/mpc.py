"""The high-level planner: the MPC second-order cone program of Garg et al. (2021), Sec. III.

The problem is docs/method.md section 2, for any continuous-time linear model ``z' = A z + B u_m``
with one input, discretised by exact zero-order hold over the period ``T``::

    min  sum_{k<N} z_k' Q z_k + v_k' R v_k + z_N' Qf z_N
    s.t. z_{k+1} = Abar z_k + Bbar v_k                 k = 0..N-1
         ||z_{k+1} - z_k||_2 <= d - c                   k = 0..N-1   (second-order cones)
         z_k in X_T (-) C   (the box X_T shrunk by c)   k = 0..N     (terminal included)
         |v_k| <= um_max                                k = 0..N-1
         ||z_0 - x||_2 <= c                                           (second-order cone)
         z_N = 0                                        if terminal == "origin"

Two options DEVIATE from the paper and are off by default (docs/reproduction.md section 3):
``reset_weight = w > 0`` adds ``w ||z_0 - x||^2`` to the cost (the planner then pays for moving
the reset away from the measured state instead of parking it on the cone's edge; ``reset_weight_c2``
states the same weight in units of ``1/c^2``, so that one value fits scenarios of different ``c``), and
``reset_radius = c' < c`` tightens the reset cone to ``||z_0 - x|| <= c'`` (the box shrink and
the rate bound keep ``c``).

The box is imposed on every ``z_k`` including ``z_N``: the paper writes ``z_k in X_T (-) C`` for
the whole horizon, and with ``terminal="none"`` the last point would otherwise be unconstrained;
with ``terminal="origin"`` the row is redundant (``0`` is inside the box) and costs nothing.

The problem is built once per :class:`MpcPlanner`; a solve only changes the measured state,
which enters the right-hand side of the reset cone (and, with ``reset_weight > 0``, the linear
cost term ``-2 w x' z_0``). Two backends solve it with Clarabel:

* ``"clarabel"``: the conic form ``A x + s = b, s in K`` assembled here with scipy.sparse,
  solved by Clarabel's own Python API; a solve rewrites the four entries of ``b`` that hold the
  state in place (``solver.update(b=(index, value))``, allowed because presolve and
  structural-zero dropping are off), with ``reset_weight > 0`` also the four entries of ``q``
  (``solver.update(q=(index, value))``, no rebuild), and re-runs the interior-point method.
* ``"cvxpy"``: the same problem as a DPP cvxpy problem with the state as a ``Parameter``
  (compiled once, re-solves skip canonicalisation), solved by cvxpy's Clarabel interface.

Infeasibility never raises. The fallback chain is: the optimum (``OPTIMAL``); else the previous
plan shifted by one period, if it is valid for the measured state (``SHIFTED``, the recursive
feasibility argument of Theorem 1); else a one-step recovery plan (``INFEASIBLE``), see
:meth:`MpcPlanner.solve`.

The settings are in :mod:`fxts_planner.mpc_settings`, the problem as each solver takes it in
:mod:`fxts_planner.mpc_backends`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from segway_sim.model import zoh

from fxts_planner.errors import ConfigError
from fxts_planner.mpc_backends import BACKENDS
from fxts_planner.mpc_settings import MpcSettings
from fxts_planner.status import INFEASIBLE, OPTIMAL, SHIFTED

__all__ = ["MpcPlanner", "MpcSettings", "Plan", "plan_violation", "shifted_sequence"]

FloatArray = npt.NDArray[np.float64]

# Tolerance on constraint residuals when a shifted plan is re-checked: above the solver's own
# feasibility tolerance (1e-8, relative), far below any physically meaningful distance.
_CHECK_TOL = 1e-6


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Plan:
    """The planner's answer for one period (arrays are read-only).

    ``z_reset = z[0]`` is the reset of the reference (``Delta_z(x)``), ``z_target = z[1]`` its
    prediction for the end of the period (the low level's target), ``u_m = v[0]`` the planner's
    input held for the period.
    """

    status: int
    """:data:`~fxts_planner.status.OPTIMAL`, ``SHIFTED`` or ``INFEASIBLE``."""

    feasible: bool
    """True iff the SOCP was solved for the measured state (only with ``OPTIMAL``)."""

    reason: str
    """Empty when optimal; otherwise why the SOCP failed and what was returned instead."""

    z: FloatArray
    """Reference states ``z_0..z_N``, shape (N+1, n)."""

    v: FloatArray
    """Planner inputs ``v_0..v_{N-1}``, shape (N,)."""

    cost: float
    """Optimal objective when ``OPTIMAL``; NaN otherwise (as in ``PlannerReference.msg``)."""

    solve_time_s: float
    """Wall time of :meth:`MpcPlanner.solve`, in seconds."""

    z_reset: FloatArray = field(init=False)
    """``z[0]``."""

    z_target: FloatArray = field(init=False)
    """``z[1]``."""

    u_m: float = field(init=False)
    """``v[0]``."""

    def __post_init__(self) -> None:
        """Freeze the arrays and derive the per-period fields."""
        object.__setattr__(self, "z", _frozen(self.z))
        object.__setattr__(self, "v", _frozen(self.v))
        object.__setattr__(self, "z_reset", self.z[0])
        object.__setattr__(self, "z_target", self.z[1])
        object.__setattr__(self, "u_m", float(self.v[0]))


def shifted_sequence(z: FloatArray, v: FloatArray, abar: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Theorem 1's candidate: ``[z_1..z_N, Abar z_N]`` and ``[v_1..v_{N-1}, 0]``."""
    z = np.asarray(z, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.vstack([z[1:], abar @ z[-1]]), np.append(v[1:], 0.0)


def plan_violation(
    *, settings: MpcSettings, abar: FloatArray, bbar: FloatArray, x: FloatArray, z: FloatArray, v: FloatArray
) -> float:
    """Largest violation of any constraint of the SOCP by ``(z, v)`` for the state ``x`` (0 if none)."""
    s = settings
    dyn = z[1:] - z[:-1] @ abar.T - np.outer(v, bbar)
    worst = [
        float(np.max(np.abs(dyn))),
        float(np.max(np.linalg.norm(np.diff(z, axis=0), axis=1))) - (s.d - s.c),
        float(np.max(np.abs(z) - s.box)),
        float(np.max(np.abs(v))) - s.um_max,
        float(np.linalg.norm(z[0] - x)) - s.reset_tol,
    ]
    if s.terminal == "origin":
        worst.append(float(np.max(np.abs(z[-1]))))
    return max(0.0, *worst)


class MpcPlanner:
    """The MPC of docs/method.md section 2 for a continuous-time ``(A, B)``, built once.

    Args:
        settings: the planner's settings (validated).
        a: continuous-time state matrix, (n, n).
        b: continuous-time input vector, (n,) or (n, 1): one input.

    Call :meth:`solve` once per period with the measured state.
    """

    def __init__(self, settings: MpcSettings, a: npt.ArrayLike, b: npt.ArrayLike) -> None:
        settings.validate()
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        n = len(settings.x_t_bounds)
        if a.shape != (n, n) or not np.all(np.isfinite(a)):
            msg = f"a must be a finite ({n}, {n}) matrix (one row per entry of x_t_bounds), got shape {a.shape}"
            raise ConfigError(msg)
        if b.size != n or b.ndim > 2 or not np.all(np.isfinite(b)):
            msg = f"b must be a finite ({n},) or ({n}, 1) vector (one input), got shape {b.shape}"
            raise ConfigError(msg)
        self.settings = settings
        abar, bbar = zoh(a, b.reshape(n), settings.period_s)
        self.abar: FloatArray = _frozen(abar)
        """Discrete state matrix ``e^{A T}``."""
        self.bbar: FloatArray = _frozen(bbar)
        """Discrete input vector ``int_0^T e^{A s} ds B``."""
        backend = BACKENDS[settings.backend]
        self._backend = backend(settings, self.abar, self.bbar)
        self._previous: Plan | None = None

    def reset(self) -> None:
        """Forget the previous plan (no shifted fallback until the next optimal solve)."""
        self._previous = None

    def cost(self, z: FloatArray, v: FloatArray, x: npt.ArrayLike | None = None) -> float:
        """The objective of ``(z, v)`` for the measured state ``x`` (needed iff ``reset_weight > 0``)."""
        s = self.settings
        zq = np.asarray(z)
        out = float(
            np.sum(zq[:-1] ** 2 * np.asarray(s.q_diag)) + s.r * np.sum(np.asarray(v) ** 2) + zq[-1] ** 2 @ np.asarray(s.qf_diag)
        )
        if s.total_reset_weight > 0.0:
            if x is None:
                msg = "cost needs the measured state x when the reset weight is > 0"
                raise ValueError(msg)
            out += s.total_reset_weight * float(np.sum((zq[0] - np.asarray(x, dtype=float)) ** 2))
        return out

    def solve(self, x_measured: npt.ArrayLike) -> Plan:
        """Plan for the measured state; never raises on infeasibility.

        Only a solver status of "solved" (Clarabel ``Solved``, cvxpy ``optimal``) counts as
        optimal; ``AlmostSolved``, iteration limits and numerical errors go to the fallbacks, with
        the solver's status in ``reason``. Order of answers:

        1. ``OPTIMAL`` (``feasible=True``): the SOCP's optimum.
        2. ``SHIFTED``: the SOCP failed but the previous returned plan, shifted by one period
           (Theorem 1), satisfies every constraint for ``x`` (checked, so it also holds with
           ``terminal="none"``, where Theorem 1 does not).
        3. ``INFEASIBLE``: a one-step recovery plan. ``z_reset = x`` (the reset cone holds
           exactly), ``u_m`` is the input in ``[-um_max, um_max]`` whose prediction
           ``z_target = Abar x + Bbar u_m`` is closest to ``X_T (-) C`` among those that keep the
           rate bound ``||z_target - x|| <= d - c`` (if none does, the one that comes nearest to
           it), ties broken by the smallest ``|u_m|``. Why this and not a hold or a projection:
           the plant is unstable, so a hold (``u_m = 0``, ``z_target = Abar x``) tells the low
           level to follow the fall; a projected, static target is not consistent with the
           model and leaves all the work to the low level's share of the input. The recovery
           plan uses the planner's full input towards the safe set, keeps
           ``z_target = Abar z_reset + Bbar u_m`` (the low level only corrects model error) and
           keeps the target within ``d`` of the plant so the low level's barrier starts in its
           domain. It may lie outside ``X_T (-) C``: nothing reachable better exists in one step.
           Its tail (``z[2:]`` = ``z[1]``, ``v[1:]`` = 0) is padding, not a trajectory; it is
           never used as a shifted plan.

        A non-finite ``x`` gives ``INFEASIBLE`` with reason ``"non-finite state"`` and the
        all-zero plan (origin reference, ``u_m = 0``: the only choice that needs no state),
        without calling the solver.
        """
        t0 = time.perf_counter()
        s = self.settings
        n, horizon = self.abar.shape[0], s.horizon
        x = np.asarray(x_measured, dtype=float).reshape(-1)
        if x.shape != (n,):
            msg = f"x_measured must have {n} entries, got {x.size}"
            raise ValueError(msg)
        if not np.all(np.isfinite(x)):
            return Plan(
                status=INFEASIBLE,
                feasible=False,
                reason="non-finite state",
                z=np.zeros((horizon + 1, n)),
                v=np.zeros(horizon),
                cost=math.nan,
                solve_time_s=time.perf_counter() - t0,
            )
        ok, reason, z, v = self._backend.solve(x)
        if ok:
            plan = Plan(
                status=OPTIMAL,
                feasible=True,
                reason="",
                z=z,
                v=v,
                cost=self.cost(z, v, x),
                solve_time_s=time.perf_counter() - t0,
            )
            self._previous = plan
            return plan
        if self._previous is not None:
            zs, vs = shifted_sequence(self._previous.z, self._previous.v, self.abar)
            if plan_violation(settings=s, abar=self.abar, bbar=self.bbar, x=x, z=zs, v=vs) <= _CHECK_TOL:
                plan = Plan(
                    status=SHIFTED,
                    feasible=False,
                    reason=f"{reason}; returned the previous plan shifted by one period (valid for this state)",
                    z=zs,
                    v=vs,
                    cost=math.nan,
                    solve_time_s=time.perf_counter() - t0,
                )
                self._previous = plan
                return plan
            reason = f"{reason}; the shifted previous plan is not valid for this state"
        z_t, u_m = self._recovery(x)
        return Plan(
            status=INFEASIBLE,
            feasible=False,
            reason=f"{reason}; returned the one-step recovery plan",
            z=np.vstack([x, np.tile(z_t, (horizon, 1))]),
            v=np.concatenate([[u_m], np.zeros(horizon - 1)]),
            cost=math.nan,
            solve_time_s=time.perf_counter() - t0,
        )

    def _recovery(self, x: FloatArray) -> tuple[FloatArray, float]:
        """``(Abar x + Bbar u, u)`` for the safe default of :meth:`solve`."""
        s = self.settings
        box, bbar = s.box, self.bbar
        drift = self.abar @ x
        bb = float(bbar @ bbar)
        if bb == 0.0:
            return drift, 0.0
        # Rate bound ||drift - x + Bbar u|| <= d - c is an interval of u (roots of a quadratic).
        r = drift - x
        rb = float(r @ bbar)
        disc = rb * rb - bb * (float(r @ r) - (s.d - s.c) ** 2)
        lo, hi = -s.um_max, s.um_max
        if disc >= 0.0:
            lo = max(lo, (-rb - math.sqrt(disc)) / bb)
            hi = min(hi, (-rb + math.sqrt(disc)) / bb)
        if disc < 0.0 or lo > hi:
            u = min(max(-rb / bb, -s.um_max), s.um_max)
            return drift + bbar * u, u

        def slope(u: float) -> float:
            # Derivative of the squared distance of drift + Bbar u to the box; non-decreasing in u.
            y = drift + bbar * u
            return float(2.0 * bbar @ (np.sign(y) * np.maximum(np.abs(y) - box, 0.0)))

        def first(pred: bool) -> float:
            # Bisection for the boundary of {u : slope(u) >= 0} (pred) or {u : slope(u) > 0}.
            a, b = lo, hi
            for _ in range(60):
                m = 0.5 * (a + b)
                if (slope(m) >= 0.0) if pred else (slope(m) > 0.0):
                    b = m
                else:
                    a = m
            return 0.5 * (a + b)

        # The minimisers form the interval [u_a, u_b]; take its point nearest to 0.
        u_a = lo if slope(lo) >= 0.0 else first(pred=True)
        u_b = hi if slope(hi) <= 0.0 else first(pred=False)
        u = min(max(0.0, u_a), u_b)
        return drift + bbar * u, u
