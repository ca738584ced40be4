"""The numerical step of fxts, in one plain module that numba compiles as it is.

What is here: the Segway's equations (:func:`dynamics`), one RK4 step (:func:`rk4_step`), the same with the
plant's true coefficients and a disturbance (:func:`dynamics_true`, :func:`rk4_step_true`), the weighted
barrier and its Lie derivatives (:func:`segway_lie`), the QP's coefficients for each mode
(:func:`qp_coefficients`), the closed-form QP with its active-set walk (:func:`solve_closed_form`), the
plan's moving reference inside a period (:func:`reference_flow`), one whole low-level control step
(:func:`control_target`, :func:`control_moving`) and the steps between two plans of the single-process
loop (:func:`advance`; :func:`advance_true` with the plant's realism). Everything the plant and the
controller compute at 10 kHz, nothing else.

Why one module, and why here (a package of its own, below both the plant and the controller):

* numba compiles a function together with every function it calls, and the compiled step is only
  bit-identical to Python if both run the same source. One module holds the whole call tree, so the
  code Python runs and the code numba compiles are the same functions, and the digest that keys the
  on-disk cache (:mod:`fxts_kernels.jit`) covers every compiled line with one file.
* The plant (``segway_sim``) and the controller (``fxts_controller``) both need it: the plant integrates
  :func:`dynamics` with :func:`rk4_step`; the controller evaluates the barrier on the same
  :func:`dynamics`, and the compiled loop runs both. A module inside either package would make the other
  import it (the plant importing the controller, or the QP living in the plant); below both, each
  package imports it and it imports neither (nor any ROS: ``.importlinter``).
* The model stays single-source: :mod:`segway_sim.model`, where a reader looks for the Segway, takes
  :func:`dynamics` from here and builds ``f`` and ``g`` from it; the Jacobians there are derived from
  these equations and checked against them by finite differences.

How it is written, so that the same source runs in Python and compiled: plain floats and tuples, no
Python objects, constants as module globals (numba freezes them when it compiles); the controller's
constants travel as one flat sequence (:func:`law`: a tuple from Python, a float64 array compiled), the
moving reference's tables as two (:func:`flow_tables`). Each function is marked :func:`~fxts_kernels.jit.kernel`
or, when Python calls it compiled, :func:`~fxts_kernels.jit.entry` with the argument types it is called
with: markers only, the module's names stay the plain functions (``fxts_kernels.jit.compiled`` gives the
machine code). Granularity: numba's dispatch from Python costs about what two Python function calls do
plus a little per argument, so a compiled kernel is one call per controller step (:func:`control_target`
returns the whole answer as a tuple) and one per plant step, never one per helper.

Bit-identical, and why it can be: numba keeps IEEE double arithmetic as written (no fast-math, no
contraction into fused multiply-adds), calls the same libm for ``sin``, ``cos``, ``exp`` and ``pow``, and
implements complex multiplication, division and ``cmath.exp`` with CPython's formulas. Where Python
raises on arithmetic and C does not (``math.cos`` of an infinity, a float power that overflows), the
kernel raises the same exception explicitly, so that both fail alike; where Python's ``cmath.exp`` would
overflow, the controller treats the time as bad input before computing it. ``tests/fxts_kernels`` compares
the two step by step over closed-loop runs and the edge cases.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from fxts_kernels.jit import entry, kernel

if TYPE_CHECKING:  # annotations only: the kernels themselves never touch numpy's Python API
    import numpy as np
    import numpy.typing as npt

__all__ = [
    "BAD_INPUT", "EXPONENTIAL", "EXP_SAFE", "FALLBACK", "FXT", "LAW_SIZE", "NOMINAL_COEFFS", "NS_PER_S", "OFF",
    "PLAUSIBLE_ABS", "RELAXED", "SOLVED", "advance", "advance_true", "clip", "control_law", "control_moving",
    "control_target", "dynamics", "dynamics_true", "ekf_predict", "flow_tables", "jacobian_terms", "law", "plausible",
    "qp_coefficients", "reference_flow", "rk4_jacobian", "rk4_step", "rk4_step_true", "segway_lie", "solve_closed_form",
]

# -- codes and bounds shared with the controller (fxts_controller.status and .controller_settings re-export them)
SOLVED = 0
RELAXED = 1
FALLBACK = 2
BAD_INPUT = 4
FXT, EXPONENTIAL, OFF = 0, 1, 2
"""The controller's modes as the integers the kernels take."""
PLAUSIBLE_ABS = 1e6
"""A state or target entry at or beyond this magnitude is bad input, not a state to control."""
NS_PER_S = 1_000_000_000

_PLAUSIBLE_SQ = PLAUSIBLE_ABS * PLAUSIBLE_ABS
_INF = math.inf
_NAN = math.nan
EXP_SAFE = 700.0
"""``|Re(lambda t)|`` below which ``cmath.exp`` cannot overflow (CPython raises from about 709.8)."""

# Physical constants of the model (dimensionless coefficients of the published equations).
_D1 = 24.7  # v' denominator: cos(theta) - 24.7
_D2 = 24.7  # omega' denominator: cos(theta)^2 - 24.7

_X4 = "UniTuple(float64, 4)"  # a state, a target, a reset: the entries' tuple type


# -- the plant ---------------------------------------------------------------------------------------------
@kernel
def dynamics(p: float, v: float, theta: float, omega: float, u: float) -> tuple[float, float, float, float]:
    """``x' = f(x) + g(x) u`` of the 4-state Segway (Gurriet et al. 2018, Sec. IV.B; Garg et al. 2021).

    State ``[p, v, theta, omega]`` (m, m/s, rad, rad/s), input ``u`` the motor voltage (V)::

        p'     = v
        v'     = ( cos(theta) (-1.8 u + 11.5 v + 9.8 sin(theta)) - 10.9 u + 68.4 v - 1.2 omega^2 sin(theta) )
                 / (cos(theta) - 24.7)
        theta' = omega
        omega' = ( (9.3 u - 58.8 v) cos(theta) + 38.6 u - 234.5 v - sin(theta) (208.3 + omega^2 cos(theta)) )
                 / (cos(theta)^2 - 24.7)

    An infinite pitch raises ``ValueError`` as Python's ``math.cos`` does (compiled, ``cos`` would return nan).
    """
    if abs(theta) == _INF:
        raise ValueError("math domain error")
    c = math.cos(theta)
    s = math.sin(theta)
    w2 = omega * omega
    v_dot = (c * (-1.8 * u + 11.5 * v + 9.8 * s) - 10.9 * u + 68.4 * v - 1.2 * w2 * s) / (c - _D1)
    omega_dot = ((9.3 * u - 58.8 * v) * c + 38.6 * u - 234.5 * v - s * (208.3 + w2 * c)) / (c * c - _D2)
    return v, v_dot, omega, omega_dot


@entry(f"({_X4}, float64, float64)")
def rk4_step(x: tuple[float, float, float, float], u: float, dt: float) -> tuple[float, float, float, float]:
    """One classical Runge-Kutta step of length ``dt`` (s) with the voltage ``u`` (V) held (zero-order hold)."""
    p, v, th, om = x
    k1 = dynamics(p, v, th, om, u)
    h2 = 0.5 * dt
    k2 = dynamics(p + h2 * k1[0], v + h2 * k1[1], th + h2 * k1[2], om + h2 * k1[3], u)
    k3 = dynamics(p + h2 * k2[0], v + h2 * k2[1], th + h2 * k2[2], om + h2 * k2[3], u)
    k4 = dynamics(p + dt * k3[0], v + dt * k3[1], th + dt * k3[2], om + dt * k3[3], u)
    s = dt / 6.0
    return (
        p + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        v + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        th + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        om + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )


NOMINAL_COEFFS = (1.8, 11.5, 9.8, 10.9, 68.4, 1.2, _D1, 9.3, 58.8, 38.6, 234.5, 208.3, 1.0, _D2)
"""The coefficients of :func:`dynamics` in the order :func:`dynamics_true` takes them: ``v'`` (u in the
cos term, v in the cos term, gravity, u, v, omega^2, denominator) then ``omega'`` (u in the cos term, v in
the cos term, u, v, gravity, omega^2, denominator)."""


@kernel
def dynamics_true(
    p: float, v: float, theta: float, omega: float, u: float, kc: Sequence[float], dv: float, dom: float,
) -> tuple[float, float, float, float]:
    """:func:`dynamics` with its coefficients ``kc`` (:data:`NOMINAL_COEFFS` order) and the accelerations
    ``dv`` (m/s^2) and ``dom`` (rad/s^2) added to ``v'`` and ``omega'``: the plant's true model.

    Written operation for operation as :func:`dynamics`, so that with ``kc = NOMINAL_COEFFS`` and no
    disturbance it returns the same bits (``x * 1.0`` is ``x``; ``x + 0.0`` is ``x`` but for ``-0.0``).
    """
    if abs(theta) == _INF:
        raise ValueError("math domain error")
    c = math.cos(theta)
    s = math.sin(theta)
    w2 = omega * omega
    v_dot = (c * (-kc[0] * u + kc[1] * v + kc[2] * s) - kc[3] * u + kc[4] * v - kc[5] * w2 * s) / (c - kc[6])
    omega_dot = ((kc[7] * u - kc[8] * v) * c + kc[9] * u - kc[10] * v - s * (kc[11] + kc[12] * w2 * c)) / (
        c * c - kc[13])
    return v, v_dot + dv, omega, omega_dot + dom


@entry(f"({_X4}, float64, float64, UniTuple(float64, 14), float64, float64)")
def rk4_step_true(
    x: tuple[float, float, float, float], u: float, dt: float, kc: Sequence[float], dv: float, dom: float,
) -> tuple[float, float, float, float]:
    """:func:`rk4_step` on :func:`dynamics_true`: the disturbance ``(dv, dom)`` held over the step like ``u``."""
    p, v, th, om = x
    k1 = dynamics_true(p, v, th, om, u, kc, dv, dom)
    h2 = 0.5 * dt
    k2 = dynamics_true(p + h2 * k1[0], v + h2 * k1[1], th + h2 * k1[2], om + h2 * k1[3], u, kc, dv, dom)
    k3 = dynamics_true(p + h2 * k2[0], v + h2 * k2[1], th + h2 * k2[2], om + h2 * k2[3], u, kc, dv, dom)
    k4 = dynamics_true(p + dt * k3[0], v + dt * k3[1], th + dt * k3[2], om + dt * k3[3], u, kc, dv, dom)
    s = dt / 6.0
    return (
        p + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        v + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        th + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        om + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )


# -- the barrier and the QP --------------------------------------------------------------------------------
@kernel
def segway_lie(
    p: float, v: float, th: float, om: float, zp: float, zv: float, zth: float, zom: float,
    zd0: float, zd1: float, zd2: float, zd3: float, half_c2: float, w0: float, w1: float, w2: float, w3: float,
) -> tuple[float, float, float]:
    """``(h, L_f h, L_g h)`` of the weighted barrier ``h = c^2/2 - e'We/2``, ``e = x - z``, on the Segway.

    ``zd`` is the reference's rate (zeros for the period's end point, ``z'(t)`` for the moving reference:
    ``h' = -e'W (x' - z')``); ``g`` is :func:`dynamics` at ``u = 1`` less at ``u = 0``, the model's own.
    """
    e0 = p - zp
    e1 = v - zv
    e2 = th - zth
    e3 = om - zom
    we0 = w0 * e0
    we1 = w1 * e1
    we2 = w2 * e2
    we3 = w3 * e3
    h = half_c2 - 0.5 * (we0 * e0 + we1 * e1 + we2 * e2 + we3 * e3)
    f0, f1, f2, f3 = dynamics(p, v, th, om, 0.0)
    _, gv, _, gom = dynamics(p, v, th, om, 1.0)
    # g has no p and theta components: p' = v and theta' = omega do not see u.
    lgh = -(we1 * (gv - f1) + we3 * (gom - f3))
    lfh = -(we0 * (f0 - zd0) + we1 * (f1 - zd1) + we2 * (f2 - zd2) + we3 * (f3 - zd3))
    return h, lfh, lgh


@kernel
def qp_coefficients(
    h: float, lfh: float, lgh: float, um: float, mode: float, alpha: float, gamma1: float, gamma2: float,
    lam: float, h_floor: float,
) -> tuple[float, float]:
    """``(e, b)`` of the QP's constraint ``L_g h u_l + e delta >= b`` (:mod:`fxts_controller.fxt_qp`).

    ``b`` is the mode's demand less ``L_f h + L_g h u_m``: ``alpha |min(0,h)|^gamma1 + alpha |min(0,h)|^gamma2``
    (``FXT``) or ``-lambda h`` (``EXPONENTIAL``); ``e = max(|h|, h_floor)`` is the slack's coefficient.
    A power that overflows raises ``OverflowError`` as Python's ``**`` does (compiled, ``pow`` returns inf).
    """
    if mode == FXT:
        if h < 0.0:
            vv = -h
            p1 = vv**gamma1
            p2 = vv**gamma2
            if (p1 == _INF or p2 == _INF) and vv != _INF:
                raise OverflowError("Numerical result out of range")
            rhs = alpha * (p1 + p2)
        else:
            rhs = 0.0
    else:
        rhs = -lam * h
    b = rhs - lfh - lgh * um
    e_slack = abs(h)
    if e_slack < h_floor:
        e_slack = h_floor
    return e_slack, b


@kernel
def solve_closed_form(
    a: float, e: float, b: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float
) -> tuple[float, float, int]:
    """``(u, s, status)``: the exact minimiser of ``0.5 u^2 + 0.5 w s^2 + q s`` s.t. ``u_lo <= u <= u_hi``,
    ``0 <= s <= s_hi``, ``a u + e s >= b``; status :data:`SOLVED`, or :data:`RELAXED` (least-violating point).

    Requires ``u_lo <= u_hi``, ``0 <= s_hi <= inf``, ``e >= 0``, ``w > 0``, finite ``a, b, q`` (not checked:
    the 10 kHz path). The cost is strictly convex and the box non-empty, so the minimiser is unique and
    the KKT conditions suffice. Either the box minimiser ``(clip(0), clip(-q/w))`` satisfies the constraint,
    or it is active with multiplier ``lam > 0``; then ``u(lam) = clip(lam a)``, ``s(lam) = clip((lam e - q)/w)``
    and ``phi(lam) = a u(lam) + e s(lam)`` is continuous, non-decreasing and piecewise linear with at most
    four breakpoints (where ``u`` or ``s`` hits a bound). Solving ``phi(lam) = b`` enumerates the active sets
    exactly: the fast path is "both variables interior", :func:`_walk` walks the breakpoints (each segment
    is one active set, a breakpoint a vertex). If ``phi`` never reaches ``b`` the constraint cannot hold in
    the box; the limit ``lam -> inf`` maximises ``a u + e s`` and, among the maximisers, minimises the cost.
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
        return u0, s0, SOLVED
    # Constraint active, both variables interior: u = lam a, s = (lam e - q)/w on the line.
    den = a * a + e * e / w
    if den > 0.0:
        lam = (b + e * q / w) / den
        u = lam * a
        s = (lam * e - q) / w
        if lam >= 0.0 and u_lo <= u <= u_hi and 0.0 <= s <= s_hi:
            return u, s, SOLVED
    return _walk(a, e, b, u_lo, u_hi, s_hi, w, q)


@kernel
def _at(lam: float, a: float, e: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float) -> tuple[float, float]:
    """``(u(lam), s(lam))``: the stationary point for the multiplier ``lam``, clipped to the box."""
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


@kernel
def _walk(a: float, e: float, b: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float) -> tuple[float, float, int]:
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
            return u, s, SOLVED
        lam0 = t
        phi0 = phi_t
    # Beyond the last breakpoint u is at a bound (or a = 0); only an unbounded slack still moves.
    if e > 0.0 and s_hi == _INF:
        lam = lam0 + (b - phi0) * w / (e * e)
        u, s = _at(lam, a, e, u_lo, u_hi, s_hi, w, q)
        return u, s, SOLVED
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
    return u, s, RELAXED


# -- the moving reference ----------------------------------------------------------------------------------
@kernel
def reference_flow(
    z_reset: Sequence[float], u_m: float, t_s: float, modal: Sequence[Sequence[complex]],
    real: Sequence[Sequence[float]], z: list[float], zdot: list[float],
) -> None:
    """``z(t)`` and ``z'(t)`` of ``z' = A z + B u_m`` from ``z(0) = z_reset``, written into ``z`` and ``zdot``.

    Closed form through ``A = V diag(lam) V^-1`` (:class:`fxts_controller.reference.ReferenceFlow` checks it
    and explains it): mode ``j`` is ``e^{lam_j t} (V^-1 z_reset)_j + (e^{lam_j t} - 1)/lam_j (V^-1 B)_j u_m``
    (``t`` for ``lam_j = 0``), ``z = V modes`` and ``z' = A z + B u_m``. The tables (:func:`flow_tables`):
    row ``j`` of ``modal`` is ``[V^-1 row j, V row j, lam_j, (V^-1 B)_j]``, row ``i`` of ``real`` is
    ``[A row i, B_i, 1 if lam_i != 0 else 0]``. ``n = len(z)``.
    """
    n = len(z)
    modes = [0j] * n
    for j in range(n):
        row = modal[j]
        q = 0j
        for k in range(n):
            q += row[k] * z_reset[k]
        lam = row[2 * n]
        el = cmath.exp(lam * t_s)
        integral = (el - 1.0) / lam if real[j][n + 1] != 0.0 else complex(t_s)
        modes[j] = el * q + integral * row[2 * n + 1] * u_m
    for i in range(n):
        row = modal[i]
        acc = 0j
        for j in range(n):
            acc += row[n + j] * modes[j]
        z[i] = acc.real
    for i in range(n):
        rrow = real[i]
        racc = rrow[n] * u_m
        for k in range(n):
            racc += rrow[k] * z[k]
        zdot[i] = racc


def flow_tables(
    lam: Sequence[complex], v: Sequence[Sequence[complex]], vinv: Sequence[Sequence[complex]],
    vinv_b: Sequence[complex], a: Sequence[Sequence[float]], b: Sequence[float], live: Sequence[bool],
) -> tuple[list[list[complex]], list[list[float]]]:
    """``(modal, real)``: the tables :func:`reference_flow` reads (plain Python; an array of each compiled)."""
    n = len(lam)
    modal = [[*vinv[j], *v[j], lam[j], vinv_b[j]] for j in range(n)]
    real = [[*a[i], b[i], 1.0 if live[i] else 0.0] for i in range(n)]
    return modal, real


# -- one low-level control step ----------------------------------------------------------------------------
L_MODE, L_U_MAX, L_HALF_C2, L_W0, L_W1, L_W2, L_W3 = 0, 1, 2, 3, 4, 5, 6
L_ALPHA, L_GAMMA1, L_GAMMA2, L_LAMBDA, L_H_FLOOR, L_S_HI, L_W, L_Q, L_T_MAX = 7, 8, 9, 10, 11, 12, 13, 14, 15
LAW_SIZE = 16


def law(
    *, mode: int, u_max: float, half_c2: float, weights: Sequence[float], alpha: float, gamma1: float,
    gamma2: float, lam: float, h_floor: float, s_hi: float, w: float, q: float, t_max: float = PLAUSIBLE_ABS,
) -> tuple[float, ...]:
    """The controller's constants as the flat sequence the control kernels read (``L_*`` are the indices).

    ``mode`` a :data:`FXT`/:data:`EXPONENTIAL`/:data:`OFF` code; ``weights`` the barrier's four;
    ``alpha, gamma1, gamma2`` the fixed-time terms, ``lam`` the exponential rate, ``h_floor`` the slack
    coefficient's floor; ``s_hi, w, q`` the slack's bound and weights; ``t_max`` the largest ``|t_s|`` the
    moving reference accepts.
    """
    out = (float(mode), u_max, half_c2, *weights, alpha, gamma1, gamma2, lam, h_floor, s_hi, w, q, t_max)
    if len(out) != LAW_SIZE:
        msg = f"the Segway's barrier has 4 weights (got {len(weights)})"
        raise ValueError(msg)
    return tuple(float(v) for v in out)


@kernel
def clip(um: float, u_max: float) -> float:
    """``um`` clipped to ``[-u_max, u_max]``; 0 when it is not finite."""
    if not (um - um == 0.0):
        return 0.0
    return min(max(um, -u_max), u_max)


@kernel
def plausible(p: float, v: float, th: float, om: float, zp: float, zv: float, zth: float, zom: float, um: float) -> bool:
    """Every state and target entry finite and below :data:`PLAUSIBLE_ABS` in magnitude, ``um`` finite.

    One sum of squares is below ``PLAUSIBLE_ABS^2`` whenever every entry is plausible, and inf or nan when
    one is not finite (``um - um`` is nan for a non-finite ``um``); only when it is not do the entries count.
    """
    ss = p * p + v * v + th * th + om * om + zp * zp + zv * zv + zth * zth + zom * zom + (um - um)
    if ss < _PLAUSIBLE_SQ:
        return True
    return (abs(p) < PLAUSIBLE_ABS and abs(v) < PLAUSIBLE_ABS and abs(th) < PLAUSIBLE_ABS
            and abs(om) < PLAUSIBLE_ABS and abs(zp) < PLAUSIBLE_ABS and abs(zv) < PLAUSIBLE_ABS
            and abs(zth) < PLAUSIBLE_ABS and abs(zom) < PLAUSIBLE_ABS and um - um == 0.0)


@kernel
def control_law(
    p: float, v: float, th: float, om: float, zp: float, zv: float, zth: float, zom: float,
    zd0: float, zd1: float, zd2: float, zd3: float, um: float, lw: Sequence[float],
) -> tuple[float, float, float, float, float, int]:
    """``(u, u_l, u_m, h, slack, status)`` for a plausible state and reference (the modes of ``fxts_controller``).

    ``off``: ``u = clip(u_m)``. Otherwise the QP; a non-finite answer is ``FALLBACK`` with ``u = clip(u_m)``,
    and ``u = u_m + u_l`` is clipped to ``u_max``.
    """
    u_max = lw[L_U_MAX]
    h, lfh, lgh = segway_lie(p, v, th, om, zp, zv, zth, zom, zd0, zd1, zd2, zd3, lw[L_HALF_C2],
                             lw[L_W0], lw[L_W1], lw[L_W2], lw[L_W3])
    mode = lw[L_MODE]
    if mode == OFF:
        return clip(um, u_max), 0.0, um, h, 0.0, SOLVED
    e_slack, b = qp_coefficients(h, lfh, lgh, um, mode, lw[L_ALPHA], lw[L_GAMMA1], lw[L_GAMMA2], lw[L_LAMBDA],
                                 lw[L_H_FLOOR])
    u_l, slack, status = solve_closed_form(lgh, e_slack, b, -u_max - um, u_max - um, lw[L_S_HI], lw[L_W], lw[L_Q])
    u = um + u_l
    if not (u - u == 0.0):
        return clip(um, u_max), 0.0, um, h, 0.0, FALLBACK
    if u > u_max:
        u = u_max
    elif u < -u_max:
        u = -u_max
    return u, u_l, um, h, slack, status


@entry(f"({_X4}, {_X4}, float64, float64[::1])")
def control_target(
    x: tuple[float, float, float, float], z: tuple[float, float, float, float], u_m: float, lw: Sequence[float],
) -> tuple[float, float, float, float, float, int]:
    """One control step on the barrier around the period's end point ``z``: ``(u, u_l, u_m, h, slack, status)``,
    the fields of ``fxts_controller.controller.ControlResult`` but the solve time.

    Bad input (:func:`plausible` false): ``(clip(u_m), 0, u_m, nan, 0, BAD_INPUT)``. ``u_m`` is taken as
    ``u_m + 0.0`` throughout (``-0.0`` becomes ``0.0``), as the controller always has.
    """
    um = u_m + 0.0
    p, v, th, om = x
    zp, zv, zth, zom = z
    if not plausible(p, v, th, om, zp, zv, zth, zom, um):
        return clip(um, lw[L_U_MAX]), 0.0, um, _NAN, 0.0, BAD_INPUT
    return control_law(p, v, th, om, zp, zv, zth, zom, 0.0, 0.0, 0.0, 0.0, um, lw)


@entry(f"({_X4}, {_X4}, float64, float64, float64[::1], complex128[:, ::1], float64[:, ::1])")
def control_moving(
    x: tuple[float, float, float, float], z_reset: tuple[float, float, float, float], u_m: float, t_s: float,
    lw: Sequence[float], modal: Sequence[Sequence[complex]], real: Sequence[Sequence[float]],
) -> tuple[float, float, float, float, float, int]:
    """One control step on the barrier around the plan's reference ``z(t_s)`` from the reset ``z_reset``
    (:func:`reference_flow`), answered as :func:`control_target` answers.

    Bad input: a reset entry or ``t_s`` implausible, ``|t_s|`` at or beyond the law's ``t_max`` (where the
    reference's exponentials would overflow), ``u_m`` not finite, or :func:`plausible` false for ``x`` and
    ``z(t_s)``.
    """
    um = u_m + 0.0
    r0, r1, r2, r3 = z_reset
    u_max = lw[L_U_MAX]
    if not (abs(r0) < PLAUSIBLE_ABS and abs(r1) < PLAUSIBLE_ABS and abs(r2) < PLAUSIBLE_ABS
            and abs(r3) < PLAUSIBLE_ABS and abs(t_s) < lw[L_T_MAX] and um - um == 0.0):
        return clip(um, u_max), 0.0, um, _NAN, 0.0, BAD_INPUT
    z = [0.0, 0.0, 0.0, 0.0]
    zd = [0.0, 0.0, 0.0, 0.0]
    reference_flow(z_reset, um, t_s, modal, real, z, zd)
    p, v, th, om = x
    if not plausible(p, v, th, om, z[0], z[1], z[2], z[3], um):
        return clip(um, u_max), 0.0, um, _NAN, 0.0, BAD_INPUT
    return control_law(p, v, th, om, z[0], z[1], z[2], z[3], zd[0], zd[1], zd[2], zd[3], um, lw)


# -- the single-process loop between two plans -------------------------------------------------------------
@entry(f"({_X4}, int64, int64, {_X4}, {_X4}, float64, boolean, int64, int64, float64, float64, "
       "float64[::1], complex128[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], "
       "float64[::1], float64[::1], int64[::1])")
def advance(
    x: tuple[float, float, float, float], k0: int, k1: int, z_target: tuple[float, float, float, float],
    z_reset: tuple[float, float, float, float], u_m: float, moving: bool, plan_ns: int, dt_ns: int, dt: float,
    u_max: float, lw: npt.NDArray[np.float64], modal: npt.NDArray[np.complex128], real: npt.NDArray[np.float64],
    xs: npt.NDArray[np.float64], us: npt.NDArray[np.float64], uls: npt.NDArray[np.float64],
    hs: npt.NDArray[np.float64], slacks: npt.NDArray[np.float64], stats: npt.NDArray[np.int64],
) -> tuple[float, float, float, float]:
    """Steps ``k0 .. k1-1`` of the lockstep loop from ``x``, written into rows of the arrays; returns ``x_k1``.

    Step ``k`` is what ``fxts_analysis.closed_loop`` does with the node's kernels: the control step
    (``t_s = (k dt_ns - plan_ns) / 1e9`` s into the plan, as the graph's controller computes it from the
    stamps), the plant's clip to ``u_max`` and one RK4 step.
    """
    for k in range(k0, k1):
        if moving:
            t_s = (k * dt_ns - plan_ns) / NS_PER_S
            u, u_l, _, h, slack, status = control_moving(x, z_reset, u_m, t_s, lw, modal, real)
        else:
            u, u_l, _, h, slack, status = control_target(x, z_target, u_m, lw)
        u = min(u_max, max(-u_max, u))
        us[k] = u
        uls[k] = u_l
        hs[k] = h
        slacks[k] = slack
        stats[k] = status
        x = rk4_step(x, u, dt)
        row = xs[k + 1]
        row[0] = x[0]
        row[1] = x[1]
        row[2] = x[2]
        row[3] = x[3]
    return x


@entry(f"({_X4}, int64, int64, {_X4}, {_X4}, float64, boolean, int64, int64, float64, float64, "
       "float64[::1], complex128[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], "
       "float64[::1], float64[::1], int64[::1], boolean, UniTuple(float64, 14), float64[:, ::1], float64[::1], "
       "int64[::1], float64[::1])")
def advance_true(
    x: tuple[float, float, float, float], k0: int, k1: int, z_target: tuple[float, float, float, float],
    z_reset: tuple[float, float, float, float], u_m: float, moving: bool, plan_ns: int, dt_ns: int, dt: float,
    u_max: float, lw: npt.NDArray[np.float64], modal: npt.NDArray[np.complex128], real: npt.NDArray[np.float64],
    xs: npt.NDArray[np.float64], us: npt.NDArray[np.float64], uls: npt.NDArray[np.float64],
    hs: npt.NDArray[np.float64], slacks: npt.NDArray[np.float64], stats: npt.NDArray[np.int64],
    true_model: bool, kc: tuple[float, ...], dist: npt.NDArray[np.float64], fifo: npt.NDArray[np.float64],
    head: npt.NDArray[np.int64], applied: npt.NDArray[np.float64],
) -> tuple[float, float, float, float]:
    """:func:`advance` on the plant's realism (``segway_sim.plant.Plant``): the command of step ``k`` goes
    into the input delay's ring ``fifo`` (its oldest entry at ``head[0]``, both updated in place; empty: no
    delay) in place of the one that comes out, which is saturated, written to ``applied[k]`` and held over step ``k`` with the disturbance
    ``dist[k]`` on the true model ``kc`` (``true_model`` false: the nominal :func:`rk4_step`)."""
    d = len(fifo)
    for k in range(k0, k1):
        if moving:
            t_s = (k * dt_ns - plan_ns) / NS_PER_S
            u, u_l, _, h, slack, status = control_moving(x, z_reset, u_m, t_s, lw, modal, real)
        else:
            u, u_l, _, h, slack, status = control_target(x, z_target, u_m, lw)
        u = min(u_max, max(-u_max, u))
        us[k] = u
        uls[k] = u_l
        hs[k] = h
        slacks[k] = slack
        stats[k] = status
        if d:
            at = head[0]
            ua = fifo[at]
            fifo[at] = u
            at += 1
            head[0] = 0 if at == d else at
        else:
            ua = u
        if ua > u_max:
            ua = u_max
        elif ua < -u_max:
            ua = -u_max
        applied[k] = ua
        if true_model:
            x = rk4_step_true(x, ua, dt, kc, dist[k, 0], dist[k, 1])
        else:
            x = rk4_step(x, ua, dt)
        row = xs[k + 1]
        row[0] = x[0]
        row[1] = x[1]
        row[2] = x[2]
        row[3] = x[3]
    return x


# -- the estimator's prediction ----------------------------------------------------------------------------
@kernel
def jacobian_terms(v: float, theta: float, omega: float) -> tuple[float, float, float, float, float, float, float, float]:
    """The non-constant entries of the exact Jacobians, on plain floats (the estimator's 10 kHz prediction).

    ``(df1/dv, df1/dtheta, df1/domega, df3/dv, df3/dtheta, df3/domega, dg1/dtheta, dg3/dtheta)``, where
    rows 1 and 3 are ``v'`` and ``omega'``; :func:`jacobian_f` and :func:`jacobian_g` are built from them
    (``df0/dv = df2/domega = 1``, every other entry 0).
    """
    c = math.cos(theta)
    s = math.sin(theta)
    w2 = omega * omega
    # v' = n1 / d1 with n1 = c (11.5 v + 9.8 s) + 68.4 v - 1.2 w^2 s, d1 = c - 24.7
    n1 = c * (11.5 * v + 9.8 * s) + 68.4 * v - 1.2 * w2 * s
    d1 = c - _D1
    dn1_dth = -s * (11.5 * v + 9.8 * s) + 9.8 * c * c - 1.2 * w2 * c
    f11 = (11.5 * c + 68.4) / d1
    f12 = (dn1_dth * d1 - n1 * (-s)) / (d1 * d1)
    f13 = -2.4 * omega * s / d1
    # omega' = n2 / d2 with n2 = -58.8 v c - 234.5 v - s (208.3 + w^2 c), d2 = c^2 - 24.7
    n2 = -58.8 * v * c - 234.5 * v - s * (208.3 + w2 * c)
    d2 = c * c - _D2
    dn2_dth = 58.8 * v * s - c * (208.3 + w2 * c) + s * s * w2
    dd2_dth = -2.0 * c * s
    f31 = (-58.8 * c - 234.5) / d2
    f32 = (dn2_dth * d2 - n2 * dd2_dth) / (d2 * d2)
    f33 = -2.0 * omega * s * c / d2
    # g: v' and omega' gain n1g / d1 and n2g / d2 per volt
    n1g = -1.8 * c - 10.9
    g12 = (1.8 * s * d1 - n1g * (-s)) / (d1 * d1)
    n2g = 9.3 * c + 38.6
    g32 = (-9.3 * s * d2 - n2g * (-2.0 * c * s)) / (d2 * d2)
    return f11, f12, f13, f31, f32, f33, g12, g32


@kernel
def _a_terms(v: float, th: float, om: float, u: float) -> tuple[float, float, float, float, float, float]:
    """The six non-constant entries of ``A(x) = df/dx + dg/dx u``: rows 1 and 3, columns v, theta and omega
    (``A[0, 1] = A[2, 3] = 1``, every other entry 0)."""
    f11, f12, f13, f31, f32, f33, g12, g32 = jacobian_terms(v, th, om)
    return f11, f12 + g12 * u, f13, f31, f32 + g32 * u, f33


@kernel
def _stage(
    a: tuple[float, float, float, float, float, float],
    b: tuple[tuple[float, float, float, float], ...],
    h: float,
) -> tuple[tuple[float, float, float, float], ...]:
    """``A (I + h B)`` for the sparse ``A`` of :func:`_a_terms` and a full ``B`` (rows): rows 0 and 2 of ``A``
    pick rows 1 and 3 of ``I + h B``."""
    a11, a12, a13, a31, a32, a33 = a
    b1, b2, b3 = b[1], b[2], b[3]
    c10, c11, c12, c13 = h * b1[0], 1.0 + h * b1[1], h * b1[2], h * b1[3]
    c20, c21, c22, c23 = h * b2[0], h * b2[1], 1.0 + h * b2[2], h * b2[3]
    c30, c31, c32, c33 = h * b3[0], h * b3[1], h * b3[2], 1.0 + h * b3[3]
    return ((c10, c11, c12, c13),
            (a11 * c10 + a12 * c20 + a13 * c30, a11 * c11 + a12 * c21 + a13 * c31,
             a11 * c12 + a12 * c22 + a13 * c32, a11 * c13 + a12 * c23 + a13 * c33),
            (c30, c31, c32, c33),
            (a31 * c10 + a32 * c20 + a33 * c30, a31 * c11 + a32 * c21 + a33 * c31,
             a31 * c12 + a32 * c22 + a33 * c32, a31 * c13 + a32 * c23 + a33 * c33))


@entry(f"({_X4}, float64, float64)")
def rk4_jacobian(
    x: tuple[float, float, float, float], u: float, dt: float,
) -> tuple[tuple[float, float, float, float], tuple[tuple[float, float, float, float], ...]]:
    """:func:`rk4_step` from ``x`` (the same arithmetic: the same next state, bit for bit) and its exact
    Jacobian ``dx'/dx`` as four rows. With ``A(x) = df/dx + dg/dx u`` and the stages ``k_i``::

        dk1 = A(x),  dk2 = A(x + dt/2 k1) (I + dt/2 dk1),  dk3 = A(x + dt/2 k2) (I + dt/2 dk2),
        dk4 = A(x + dt k3) (I + dt dk3),  F = I + dt/6 (dk1 + 2 dk2 + 2 dk3 + dk4)
    """
    p, v, th, om = x
    k1 = dynamics(p, v, th, om, u)
    h2 = 0.5 * dt
    x2 = (p + h2 * k1[0], v + h2 * k1[1], th + h2 * k1[2], om + h2 * k1[3])
    k2 = dynamics(x2[0], x2[1], x2[2], x2[3], u)
    x3 = (p + h2 * k2[0], v + h2 * k2[1], th + h2 * k2[2], om + h2 * k2[3])
    k3 = dynamics(x3[0], x3[1], x3[2], x3[3], u)
    x4 = (p + dt * k3[0], v + dt * k3[1], th + dt * k3[2], om + dt * k3[3])
    k4 = dynamics(x4[0], x4[1], x4[2], x4[3], u)
    s = dt / 6.0
    nxt = (
        p + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        v + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        th + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        om + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )
    a11, a12, a13, a31, a32, a33 = _a_terms(v, th, om, u)
    d1 = ((0.0, 1.0, 0.0, 0.0), (0.0, a11, a12, a13), (0.0, 0.0, 0.0, 1.0), (0.0, a31, a32, a33))
    d2 = _stage(_a_terms(x2[1], x2[2], x2[3], u), d1, h2)
    d3 = _stage(_a_terms(x3[1], x3[2], x3[3], u), d2, h2)
    d4 = _stage(_a_terms(x4[1], x4[2], x4[3], u), d3, dt)
    rows = (_jacobian_row(d1[0], d2[0], d3[0], d4[0], s, 0), _jacobian_row(d1[1], d2[1], d3[1], d4[1], s, 1),
            _jacobian_row(d1[2], d2[2], d3[2], d4[2], s, 2), _jacobian_row(d1[3], d2[3], d3[3], d4[3], s, 3))
    return nxt, rows


@kernel
def _jacobian_row(
    r1: tuple[float, float, float, float], r2: tuple[float, float, float, float],
    r3: tuple[float, float, float, float], r4: tuple[float, float, float, float], s: float, i: int,
) -> tuple[float, float, float, float]:
    """Row ``i`` of ``I + s (dk1 + 2 dk2 + 2 dk3 + dk4)``."""
    return (s * (r1[0] + 2.0 * (r2[0] + r3[0]) + r4[0]) + (1.0 if i == 0 else 0.0),
            s * (r1[1] + 2.0 * (r2[1] + r3[1]) + r4[1]) + (1.0 if i == 1 else 0.0),
            s * (r1[2] + 2.0 * (r2[2] + r3[2]) + r4[2]) + (1.0 if i == 2 else 0.0),
            s * (r1[3] + 2.0 * (r2[3] + r3[3]) + r4[3]) + (1.0 if i == 3 else 0.0))


@entry(f"({_X4}, float64[:, ::1], float64, float64, float64, float64[::1])")
def ekf_predict(
    x: tuple[float, float, float, float], p: npt.NDArray[np.float64], u: float, dt: float, u_max: float,
    q: npt.NDArray[np.float64],
) -> tuple[float, float, float, float]:
    """The extended Kalman filter's prediction over one plant step: the next state (the plant's RK4 with
    ``u`` saturated at ``u_max``, as the plant saturates it) returned, and the covariance ``p`` (4 x 4,
    C order) replaced in place by ``F p F^T + diag(q)``, ``F`` the step's exact Jacobian."""
    u = u_max if u > u_max else -u_max if u < -u_max else u
    nxt, f = rk4_jacobian(x, u, dt)
    fp0 = (0.0, 0.0, 0.0, 0.0)
    fp = [fp0, fp0, fp0, fp0]  # rows of F p
    for i in range(4):
        fi = f[i]
        fp[i] = (fi[0] * p[0, 0] + fi[1] * p[1, 0] + fi[2] * p[2, 0] + fi[3] * p[3, 0],
                 fi[0] * p[0, 1] + fi[1] * p[1, 1] + fi[2] * p[2, 1] + fi[3] * p[3, 1],
                 fi[0] * p[0, 2] + fi[1] * p[1, 2] + fi[2] * p[2, 2] + fi[3] * p[3, 2],
                 fi[0] * p[0, 3] + fi[1] * p[1, 3] + fi[2] * p[2, 3] + fi[3] * p[3, 3])
    for i in range(4):
        a = fp[i]
        for j in range(4):
            fj = f[j]
            p[i, j] = a[0] * fj[0] + a[1] * fj[1] + a[2] * fj[2] + a[3] * fj[3] + (q[i] if i == j else 0.0)
    return nxt
