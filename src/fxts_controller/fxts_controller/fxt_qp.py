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

General form and solver
-----------------------
::

    min 0.5 u^2 + 0.5 w s^2 + q s   s.t.  u_lo <= u <= u_hi,  0 <= s <= s_hi,  a u + e s >= b

with ``a = L_g h``, ``e = |h| >= 0`` (or its floor), ``b = rhs - L_f h - L_g h u_m``. The cost is strictly
convex (``w > 0``) and the box non-empty, so the minimiser is unique; :func:`solve_closed_form` finds it
exactly by walking the active sets of the multiplier's piecewise-linear path, and where the constraint
cannot hold anywhere in the box (e.g. ``L_g h = 0`` with ``h = 0``, or a bounded slack) it returns the
least-violating point, status ``RELAXED``. The solver is the kernel
:func:`fxts_kernels.segway.solve_closed_form` (the method in its docstring), which the controller's step
runs compiled where numba is installed; this module gives it its named result.
"""

from __future__ import annotations

from typing import NamedTuple

from fxts_kernels import segway

__all__ = ["QpSolution", "max_constraint_value", "solve_closed_form"]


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
    (not checked: this is the 10 kHz path). :func:`fxts_kernels.segway.solve_closed_form`, named.
    """
    return _new(QpSolution, segway.solve_closed_form(a, e, b, u_lo, u_hi, s_hi, w, q))
