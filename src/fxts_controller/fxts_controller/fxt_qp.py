"""The low-level barrier QP (one input, one slack) and its exact closed-form solver.

Sign convention (the only one used in this package)
----------------------------------------------------
Decision variables: the low-level voltage ``u_l`` (V) and the slack ``delta >= 0``. With
``h = h_i(x)`` and the planner's input ``u_m`` the fixed-time (FxT) barrier constraint is::

    L_f h + L_g h (u_m + u_l) >= -delta |h| + alpha |min(0,h)|^gamma1 + alpha |min(0,h)|^gamma2

Why these signs. Outside ``C_i`` (``h < 0``) put ``V = -h = |h| > 0``; then ``V' = -h'`` and the
constraint reads ``V' <= delta V - alpha V^gamma1 - alpha V^gamma2``, Garg & Panagou's fixed-time
condition with a non-negative ``delta`` that *relaxes* it (``rho = delta/(2 alpha)`` sets the
domain and time bound, :func:`fxts_controller.fxt_params.fxt_domain`). Inside ``C_i``
(``h >= 0``) the power terms vanish and it reads ``h' >= -delta h``: the CBF condition with
``delta >= 0`` as a free linear class-K gain, again relaxing as ``delta`` grows. The magnitudes
``|min(0,h)|^gamma`` are what make the non-integer powers defined and push ``h`` up when
``h < 0``. The paper writes ``-delta h + alpha min{0,h}^gamma...`` with the opposite sign of
``delta``, and its cost weight named ``c`` is not the radius ``c``.

The exponential baseline uses the same shape with ``-lambda h`` in place of the power terms.

Cost ``0.5 u_l^2 + 0.5 w_delta delta^2 + c_delta delta`` with ``w_delta > 0``, ``c_delta >= 0``;
bounds ``u_lo <= u_l <= u_hi`` (from ``|u_m + u_l| <= u_max``) and ``0 <= delta <= delta_max``.

General form solved here
------------------------
::

    min 0.5 u^2 + 0.5 w s^2 + q s   s.t.  u_lo <= u <= u_hi,  0 <= s <= s_hi,  a u + e s >= b

with ``a = L_g h``, ``e = |h| >= 0``, ``b = rhs - L_f h - L_g h u_m``. The cost is strictly
convex (``w > 0``) and the box is non-empty, so the minimiser is unique and the KKT conditions
are sufficient. Either the box minimiser ``(clip(0), clip(-q/w))`` satisfies ``a u + e s >= b``,
or the linear constraint is active with multiplier ``lam > 0``; stationarity then gives
``u(lam) = clip(lam a, u_lo, u_hi)`` and ``s(lam) = clip((lam e - q)/w, 0, s_hi)``, and
``phi(lam) = a u(lam) + e s(lam)`` is continuous, non-decreasing and piecewise linear with at
most four breakpoints (where ``u`` or ``s`` hits a bound). Solving ``phi(lam) = b`` enumerates
the active sets exactly: the fast path is "both variables interior", the general path walks
the breakpoints (each segment is one active set, a breakpoint is a vertex).

If ``phi`` never reaches ``b`` the constraint cannot hold anywhere in the box (e.g.
``L_g h = 0`` with ``h = 0``, or a bounded slack). The solver then returns the least-violating
point, the limit of ``(u(lam), s(lam))`` as ``lam -> inf``: it maximises ``a u + e s`` over the
box and, among the maximisers (``a = 0`` or ``e = 0``), minimises the cost; status ``RELAXED``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from fxts_controller.status import RELAXED, SOLVED

__all__ = ["QpSolution", "exponential_rhs", "fxt_rhs", "max_constraint_value", "solve_closed_form"]

_INF = math.inf


class QpSolution(NamedTuple):
    """Solution of the two-variable QP."""

    u: float
    """The input variable (``u_l``, V)."""
    s: float
    """The slack variable (``delta``, 1/s)."""
    status: int
    """:data:`~fxts_controller.status.SOLVED` or :data:`~fxts_controller.status.RELAXED`."""


# tuple.__new__ skips the generated Python-level NamedTuple constructor (about 0.3 us per call).
_new = tuple.__new__


def fxt_rhs(h: float, alpha: float, gamma1: float, gamma2: float) -> float:
    """``alpha |min(0,h)|^gamma1 + alpha |min(0,h)|^gamma2``: the FxT demand on ``h'`` (1/s)."""
    if h >= 0.0:
        return 0.0
    v = -h
    return alpha * (v**gamma1 + v**gamma2)


def exponential_rhs(h: float, rate: float) -> float:
    """``-lambda h``: the exponential baseline's demand on ``h'``."""
    return -rate * h


def max_constraint_value(a: float, e: float, u_lo: float, u_hi: float, s_hi: float) -> float:
    """``sup a u + e s`` over the box (``inf`` when ``e > 0`` and ``s_hi = inf``)."""
    top = a * u_hi if a > 0.0 else (a * u_lo if a < 0.0 else 0.0)
    if e > 0.0:
        top += e * s_hi
    return top


def solve_closed_form(
    a: float, e: float, b: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float
) -> QpSolution:
    """Exact minimiser of ``0.5 u^2 + 0.5 w s^2 + q s`` s.t. box and ``a u + e s >= b``.

    Requires ``u_lo <= u_hi``, ``0 <= s_hi <= inf``, ``e >= 0``, ``w > 0``, finite ``a, b, q``
    (not checked: this is the 10 kHz path). See the module docstring for the method.
    """
    # Box minimiser of the cost.
    if u_lo > 0.0:
        u0 = u_lo
    elif u_hi < 0.0:
        u0 = u_hi
    else:
        u0 = 0.0
    s0 = -q / w
    if s0 <= 0.0:  # also turns -0.0 into 0.0
        s0 = 0.0
    elif s0 > s_hi:
        s0 = s_hi
    if a * u0 + e * s0 >= b:
        return _new(QpSolution, (u0, s0, SOLVED))
    # Constraint active, both variables interior: u = lam a, s = (lam e - q)/w on the line.
    den = a * a + e * e / w
    if den > 0.0:
        lam = (b + e * q / w) / den
        u = lam * a
        s = (lam * e - q) / w
        if lam >= 0.0 and u_lo <= u <= u_hi and 0.0 <= s <= s_hi:
            return _new(QpSolution, (u, s, SOLVED))
    return _walk(a, e, b, u_lo, u_hi, s_hi, w, q)


def _at(lam: float, a: float, e: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float) -> tuple[float, float]:
    u = lam * a
    if u < u_lo:
        u = u_lo
    elif u > u_hi:
        u = u_hi
    s = (lam * e - q) / w
    if s < 0.0:
        s = 0.0
    elif s > s_hi:
        s = s_hi
    return u, s


def _walk(a: float, e: float, b: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float) -> QpSolution:
    """General active-set path: find ``lam >= 0`` with ``phi(lam) = b`` across the breakpoints."""
    breaks = []
    if a != 0.0:
        for t in (u_lo / a, u_hi / a):
            if t > 0.0:
                breaks.append(t)
    if e > 0.0:
        for t in (q / e, (w * s_hi + q) / e):
            if 0.0 < t < _INF:
                breaks.append(t)
    breaks.sort()
    lam0 = 0.0
    u, s = _at(0.0, a, e, u_lo, u_hi, s_hi, w, q)
    phi0 = a * u + e * s
    for t in breaks:
        u, s = _at(t, a, e, u_lo, u_hi, s_hi, w, q)
        phi_t = a * u + e * s
        if phi_t >= b:
            # phi is linear on [lam0, t]: interpolate, then evaluate the active set there.
            lam = lam0 + (b - phi0) * (t - lam0) / (phi_t - phi0)
            u, s = _at(lam, a, e, u_lo, u_hi, s_hi, w, q)
            return _new(QpSolution, (u, s, SOLVED))
        lam0 = t
        phi0 = phi_t
    # Beyond the last breakpoint u is at a bound (or a = 0); only an unbounded slack still moves.
    if e > 0.0 and s_hi == _INF:
        lam = lam0 + (b - phi0) * w / (e * e)
        u, s = _at(lam, a, e, u_lo, u_hi, s_hi, w, q)
        return _new(QpSolution, (u, s, SOLVED))
    # Infeasible: the limit lam -> inf maximises a u + e s, ties broken by the cost.
    if a > 0.0:
        u = u_hi
    elif a < 0.0:
        u = u_lo
    else:
        u = u_lo if u_lo > 0.0 else (u_hi if u_hi < 0.0 else 0.0)
    if e > 0.0:
        s = s_hi
    else:
        s = min(max(-q / w, 0.0), s_hi)
    return _new(QpSolution, (u, s, RELAXED))
