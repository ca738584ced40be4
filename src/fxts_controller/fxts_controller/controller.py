"""The low-level controller: one barrier QP per tick around the planner's input ``u_m``.

``LowLevelController.step(x, z_target, u_m)`` returns ``u = u_m + u_l`` with ``|u| <= u_max``;
the QP and its sign convention are documented in :mod:`fxts_controller.fxt_qp`. Modes:

* ``"fxt"``: the fixed-time condition ``h' >= -delta |h| + alpha |min(0,h)|^g1 + alpha |min(0,h)|^g2``.
* ``"exponential"``: the baseline ``h' >= -lambda h - delta |h|`` (Ames et al. 2017's exponential
  CBF/CLF rate), with ``lambda`` from :attr:`ControllerSettings.exp_rate_rule`.
* ``"off"``: ``u_l = 0``, ``u = clip(u_m)``.

Bad input (status ``BAD_INPUT``, ``u = clip(u_m)`` or 0): a non-finite state, target or ``u_m``,
or a state or target entry with ``|value| >= PLAUSIBLE_ABS``. No Segway state comes near that
bound (metres, radians), the planner ignores such states and the node rejects such references
by the same rule; beyond it the barrier and its Lie derivatives overflow double precision (a
squared error of 1e300) and the QP's answer would mean nothing.

Barrier reference (:attr:`ControllerSettings.reference`): ``"target"`` is the paper's ``h_i`` on
the fixed end point ``z_i``; ``"moving"`` (a DEVIATION) puts the same barrier on the planner's
reference ``z(t)`` inside the period, which needs ``step(..., z_reset=, t_s=)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from segway_sim.model import SegwayModel, dynamics

from fxts_controller.errors import ConfigError
from fxts_controller.fxt_params import FxtParams, r_bar_at
from fxts_controller.fxt_qp import solve_closed_form
from fxts_controller.reference import ReferenceFlow
from fxts_controller.status import BAD_INPUT, FALLBACK, SOLVED

__all__ = ["MODES", "PLAUSIBLE_ABS", "ControlResult", "ControllerSettings", "LowLevelController"]

MODES = ("fxt", "exponential", "off")
REFERENCES = ("target", "moving")
SLACK_BOUNDS = ("none", "assumption3")
SOLVERS = ("closed_form", "osqp")
PLAUSIBLE_ABS = 1e6
"""A state or target entry at or beyond this magnitude is bad input, not a state to control."""
_PLAUSIBLE_SQ = PLAUSIBLE_ABS * PLAUSIBLE_ABS


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of :class:`LowLevelController`; validated when the controller is built."""

    mode: str = "fxt"
    """``"fxt"``, ``"exponential"`` or ``"off"`` (see the module docstring)."""
    u_max: float = 25.0
    """Input bound (V): ``|u_m + u_l| <= u_max``."""
    fxt: FxtParams = field(default_factory=FxtParams)
    """Fixed-time parameters (``mu, k, r, T, c, d``, the alpha rule)."""
    w_delta: float = 1e-3
    """Quadratic slack weight ``w_delta > 0`` in ``0.5 w_delta delta^2``.

    Default ``1e-3`` (cheap slack), chosen by closed-loop measurement (docs/reproduction.md):
    the QP then meets the FxT demand with the input only where that is cheap and relaxes it
    (``delta |h|``) where the demand exceeds what ``|u| <= u_max`` and the relative degree allow.
    ``w_delta >= 1e-2`` saturates the input and makes the MPC infeasible at ``t = T`` in the
    paper's scenario 1. The paper leaves the weight open; the MATLAB reference uses 10.
    """
    c_delta: float = 0.0
    """Linear slack weight ``c_delta >= 0`` (the paper's ``c``; the MATLAB reference's 10).

    Default 0: any ``c_delta >= 1`` with the cheap quadratic weight behaves like an expensive
    slack (scenario 1 ratio 3.9, MPC infeasible at ``T``; docs/reproduction.md).
    """
    slack_bound: str = "none"
    """``"none"`` (``delta_max = inf``) or ``"assumption3"`` (``delta_max = 2 alpha r_bar``)."""
    exp_rate_rule: str | float = "matched"
    """Exponential rate ``lambda`` (1/s): a positive float, or ``"matched"``.

    ``"matched"``: ``lambda = alpha (V_max^(gamma1-1) + V_max^(gamma2-1))``, ``V_max = (d^2-c^2)/2``,
    so that at the edge of ``D_i`` both conditions demand the same decay ``V' <= -lambda V``;
    inside, the fixed-time one demands more (``V^(gamma2-1)`` grows as ``V -> 0``). The rule is
    stated before any comparison and is not tuned against either method.
    """
    barrier_weights: tuple[float, ...] = (10.0, 1.0, 10.0, 1.0)
    """Diagonal of ``W`` in ``h = c^2/2 - e'We/2`` (one entry per state, each ``>= 1``).

    ``W >= I`` makes ``{h >= 0}`` a subset of the paper's ball ``||x - z_i|| <= c``, so reaching
    it is a valid strengthening of the paper's condition; ``(1, 1, 1, 1)`` is the paper's ``h``.
    Default ``(10, 1, 10, 1)``: weight 10 on the position and pitch errors, the two states the
    input does not reach at first order (``g`` has no ``p``, ``theta`` component) and the ones the
    MPC's active reset cone leaves the error in (about 0.9 c along ``p``). Chosen by closed-loop
    measurement against the paper's ``I`` and the MATLAB ``(1, 10, 10, 10)``
    (docs/reproduction.md); it is a strengthening, so every guarantee of the paper's ``h`` holds.
    """
    reference: str = "target"
    """What the barrier measures the error to: ``"target"`` (default, the paper) or ``"moving"``.

    ``"target"``: ``e = x - z_i``, the period's end point, constant over the period (the paper's
    ``h_i``). ``"moving"``: a DEVIATION, ``e = x - z(t)`` with ``z(t)`` the planner's own
    reference inside the period (:class:`fxts_controller.reference.ReferenceFlow`: from the reset
    ``z(0) = z_reset`` under ``z' = A z + B u_m``, ``A, B`` the model's linearisation at 0, the
    planner's), and ``L_f h = -e'W (f(x) - z'(t))``. Since ``z(T) = z_i``, ``h >= 0`` at ``t = T`` is
    still the paper's ``||x(iT) - z_i|| <= c``. Why: the end point is up to ``d - c`` away at the
    start of a period, and the fixed-time demand then drives ``x`` straight at it, across the
    reference's own path; the moving reference starts next to ``x`` (the reset) and the barrier
    only has to absorb the model error along the way (docs/reproduction.md, section 6). A step
    without ``z_reset`` (the node's stale-reference case) uses the target.
    """
    slack_floor: float = 0.0
    """DEVIATION from the paper when > 0: the slack enters as ``delta max(|h|, eps)``, ``eps = slack_floor c^2/2``.

    ``>= 0``; 0 (default) is the paper's ``delta |h|``. The robust profile uses 10.

    Why (sampled-data regularisation). The QP's solution is ``u_l = lam L_g h`` with
    ``lam = b / (L_g h^2 + |h|^2 / w_delta)`` while the constraint is active: the slack's
    coefficient ``|h|`` is the only thing that keeps the gain finite where ``L_g h`` crosses 0,
    which on the Segway it does whenever the error turns through the ``p``, ``theta`` plane
    (``g`` has no ``p``, ``theta`` entries). As ``h -> 0-`` that coefficient vanishes: the
    gradient of the constraint in the decision variables, ``(L_g h, |h|)``, is no longer bounded
    away from zero, the regularity condition under which a QP controller is Lipschitz (Morris,
    Powell and Ames, "Continuity and smoothness properties of nonlinear optimization-based
    feedback controllers", IEEE CDC 2015). A sampled-data barrier argument needs exactly that
    Lipschitz constant to bound what happens between samples (Breeden, Garg and Panagou,
    "Control barrier functions in sampled-data systems", IEEE L-CSS 6, 2022): with the paper's
    coefficient no finite inter-sample margin exists near ``h = 0``, and under the 10 kHz hold the
    input chatters between about +-7 and +-25 V (docs/reproduction.md). A margin on the demand
    cannot fix a gain that is unbounded, so the regularisation is on the gain: with the floor
    ``eps`` the peak gain is bounded by ``sqrt(w_delta) / (2 eps)`` per unit of ``b``, and near
    ``C_i`` the relaxation becomes the constant-coefficient one of the relaxed CLF-QP (Ames,
    Galloway, Sreenath and Grizzle, "Rapidly exponentially stabilizing control Lyapunov
    functions and hybrid zero dynamics", IEEE TAC 2014). Chosen over a smoothed power term
    (``|h|^gamma2`` has an unbounded slope too, but the measured chattering sits at ``|h|`` of
    0.1 to 1.5 ``c^2/2``, where that slope is finite) and over a hold-off inside ``C_i`` (the
    chattering is outside it).

    What is kept. Where ``|h| >= eps`` the condition is the paper's exactly, so the fixed-time
    argument (Definition 3, ``rho = delta/(2 alpha)``) holds there unchanged; inside the band
    ``|h| < eps`` the slack relaxes by at most ``delta eps``, and an expensive slack
    (``delta* ~ 0``, the fixed-time theorem's setting) is not changed at all.
    """
    solver: str = "closed_form"
    """``"closed_form"`` (:func:`~fxts_controller.fxt_qp.solve_closed_form`) or ``"osqp"``."""

    def validate(self) -> ControllerSettings:
        """Raise :class:`ConfigError` naming the first violated rule; return ``self``."""
        if self.mode not in MODES:
            msg = f"controller.mode must be one of {MODES} (got {self.mode!r})"
            raise ConfigError(msg)
        if not 0.0 < self.u_max < math.inf:
            msg = f"controller.u_max must be finite and > 0 (got {self.u_max!r})"
            raise ConfigError(msg)
        if not isinstance(self.fxt, FxtParams):
            msg = f"controller.fxt must be an FxtParams (got {type(self.fxt).__name__})"
            raise ConfigError(msg)
        self.fxt.validate()
        if not 0.0 < self.w_delta < math.inf:
            msg = f"controller.w_delta must be finite and > 0 (got {self.w_delta!r})"
            raise ConfigError(msg)
        if not 0.0 <= self.c_delta < math.inf:
            msg = f"controller.c_delta must be finite and >= 0 (got {self.c_delta!r})"
            raise ConfigError(msg)
        if self.slack_bound not in SLACK_BOUNDS:
            msg = f"controller.slack_bound must be one of {SLACK_BOUNDS} (got {self.slack_bound!r})"
            raise ConfigError(msg)
        rule = self.exp_rate_rule
        if isinstance(rule, str):
            if rule != "matched":
                msg = f"controller.exp_rate_rule must be 'matched' or a float > 0 (got {rule!r})"
                raise ConfigError(msg)
        elif isinstance(rule, bool) or not isinstance(rule, (int, float)) or not 0.0 < rule < math.inf:
            msg = f"controller.exp_rate_rule must be 'matched' or a float > 0 (got {rule!r})"
            raise ConfigError(msg)
        w = self.barrier_weights
        try:
            w_ok = len(w) >= 1 and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) and 1.0 <= v < math.inf for v in w
            )
        except TypeError:
            w_ok = False
        if not w_ok:
            msg = f"controller.barrier_weights must be a sequence of finite numbers >= 1 (W >= I) (got {w!r})"
            raise ConfigError(msg)
        if self.reference not in REFERENCES:
            msg = f"controller.reference must be one of {REFERENCES} (got {self.reference!r})"
            raise ConfigError(msg)
        floor = self.slack_floor
        if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not 0.0 <= floor < math.inf:
            msg = f"controller.slack_floor must be a finite number >= 0 (got {floor!r})"
            raise ConfigError(msg)
        if self.solver not in SOLVERS:
            msg = f"controller.solver must be one of {SOLVERS} (got {self.solver!r})"
            raise ConfigError(msg)
        return self

    @property
    def v_max(self) -> float:
        """Largest ``V = -h`` on ``D_i`` for the weighted barrier: ``(max(W) d^2 - c^2)/2``.

        With ``W = I`` this is the paper's ``(d^2 - c^2)/2`` (:attr:`FxtParams.v_max`); with a
        weighted barrier ``V`` on the edge of ``D_i`` reaches ``max(W) d^2/2 - c^2/2`` along the
        most weighted axis, and every quantity defined on the edge of ``D_i`` (the matched
        exponential rate, Assumption 3's ``r_bar``) must use that value.
        """
        p = self.fxt
        return 0.5 * (max(self.barrier_weights) * p.d * p.d - p.c * p.c)

    @property
    def exp_rate(self) -> float:
        """The exponential baseline's ``lambda`` (1/s) by :attr:`exp_rate_rule`."""
        if isinstance(self.exp_rate_rule, str):
            p = self.fxt
            v_max = self.v_max
            return p.alpha * (v_max ** (p.gamma1 - 1.0) + v_max ** (p.gamma2 - 1.0))
        return float(self.exp_rate_rule)

    @property
    def r_bar(self) -> float:
        """Assumption 3's bound on ``delta/(2 alpha)`` for this (possibly weighted) barrier."""
        return r_bar_at(self.fxt.mu, self.fxt.k, self.v_max)

    @property
    def delta_max(self) -> float:
        """Slack bound (1/s): ``inf`` or Assumption 3's ``2 alpha r_bar`` (both modes)."""
        if self.slack_bound == "assumption3":
            return 2.0 * self.fxt.alpha * self.r_bar
        return math.inf


class ControlResult(NamedTuple):
    """Outcome of one :meth:`LowLevelController.step`."""

    u: float
    """Applied input ``u_m + u_l`` (V), finite, ``|u| <= u_max``."""
    u_l: float
    """Low-level correction (V)."""
    u_m: float
    """Planner input as received (may be non-finite when ``status`` is ``BAD_INPUT``)."""
    h: float
    """Barrier value ``h_i(x)`` (nan when ``status`` is ``BAD_INPUT``)."""
    slack: float
    """Slack ``delta`` (1/s)."""
    status: int
    """A code of :mod:`fxts_controller.status`."""
    solve_time_s: float
    """Wall time of the QP solve (s)."""


_new = tuple.__new__
_isfinite = math.isfinite
_perf = time.perf_counter

MODE_CODES = {"fxt": 0, "exponential": 1, "off": 2}
"""``mode`` as the integer the plain-float functions below take."""
_FXT, _EXPONENTIAL, _OFF = 0, 1, 2
_NO_ZDOT = (0.0, 0.0, 0.0, 0.0)  # subtracting 0.0 is exact: the end-point barrier is unchanged


def segway_lie(
    p: float, v: float, th: float, om: float, zp: float, zv: float, zth: float, zom: float,
    zd0: float, zd1: float, zd2: float, zd3: float, half_c2: float, wts: tuple[float, float, float, float],
) -> tuple[float, float, float]:
    """``(h, L_f h, L_g h)`` of the weighted barrier on the Segway, on plain floats (the 10 kHz path).

    ``z`` is the barrier's reference and ``zd`` its rate (zeros for the period's end point, ``z'(t)``
    for the moving reference: ``h' = -e'W (x' - z')``). Module-level and free of Python objects so
    that the single-process loop can run the same function compiled (``fxts_analysis.compiled_loop``).
    """
    e0 = p - zp
    e1 = v - zv
    e2 = th - zth
    e3 = om - zom
    w0, w1, w2, w3 = wts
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


def qp_coefficients(
    h: float, lfh: float, lgh: float, um: float, mode: int, alpha: float, gamma1: float, gamma2: float,
    lam: float, h_floor: float,
) -> tuple[float, float]:
    """``(e, b)`` of the QP's constraint ``L_g h u_l + e delta >= b`` (:mod:`fxts_controller.fxt_qp`).

    ``b`` is the mode's demand (fixed-time power terms or the exponential rate) less ``L_f h + L_g h u_m``;
    ``e = max(|h|, h_floor)`` is the slack's coefficient. ``mode`` is a :data:`MODE_CODES` value, not ``off``.
    """
    if mode == _FXT:
        if h < 0.0:
            vv = -h
            rhs = alpha * (vv**gamma1 + vv**gamma2)
        else:
            rhs = 0.0
    else:
        rhs = -lam * h
    b = rhs - lfh - lgh * um
    e_slack = abs(h)
    if e_slack < h_floor:
        e_slack = h_floor
    return e_slack, b


class LowLevelController:
    """Barrier-QP low-level controller; ``step`` never raises and always returns a bounded ``u``."""

    def __init__(self, settings: ControllerSettings | None = None, model: Any = None) -> None:
        """Validate ``settings`` and precompute the constants of the hot path.

        ``model`` needs ``f(x)`` and ``g(x)`` (arrays, shape (n,)); the default, a
        :class:`segway_sim.model.SegwayModel`, takes a float-only fast path.
        """
        self.settings = (settings if settings is not None else ControllerSettings()).validate()
        self.model = model if model is not None else SegwayModel()
        s = self.settings
        p = s.fxt
        self._mode_code = MODE_CODES[s.mode]
        self._u_max = float(s.u_max)
        self._half_c2 = 0.5 * p.c * p.c
        self._demand = (p.alpha, p.gamma1, p.gamma2, s.exp_rate, float(s.slack_floor) * self._half_c2)
        """The arguments of :func:`qp_coefficients` after ``mode``."""
        self._w = float(s.w_delta)
        self._q = float(s.c_delta)
        self._s_hi = s.delta_max
        self._segway = isinstance(self.model, SegwayModel)
        self._wts = tuple(float(v) for v in s.barrier_weights)
        if self._segway and len(self._wts) != 4:
            msg = f"controller.barrier_weights needs 4 entries for the Segway (got {len(self._wts)})"
            raise ConfigError(msg)
        self._flow: ReferenceFlow | None = None
        if s.reference == "moving":
            linearize = getattr(self.model, "linearization", None)
            if linearize is None:
                msg = "controller.reference = 'moving' needs a model with linearization() (the planner's A, B)"
                raise ConfigError(msg)
            a, b = linearize()
            self._flow = ReferenceFlow(a, b)
        if s.solver == "osqp":
            from fxts_controller.osqp_solver import OsqpQpSolver

            self._solve = OsqpQpSolver().solve
        else:
            self._solve = solve_closed_form

    @property
    def constants(self) -> tuple[int, float, tuple[float, ...], tuple[float, ...], float, float, float]:
        """``(mode code, c^2/2, W, demand, delta_max, w_delta, c_delta)``: the constants :meth:`step` hands
        to :func:`segway_lie`, :func:`qp_coefficients` and the QP (``demand`` as ``qp_coefficients`` takes it)."""
        return self._mode_code, self._half_c2, self._wts, self._demand, self._s_hi, self._w, self._q

    def step(
        self, x: Sequence[float], z_target: Sequence[float], u_m: float,
        z_reset: Sequence[float] | None = None, t_s: float = 0.0,
    ) -> ControlResult:
        """One tick: state ``x``, the period's target ``z_i``, the planner's input ``u_m`` (V).

        With ``reference="moving"``, ``z_reset`` (the plan's reset ``z_{i|i}``) and ``t_s`` (s since
        the plan's boundary) give the barrier's moving reference; without ``z_reset`` the target is
        used. Both are ignored with ``reference="target"``.
        """
        u_max = self._u_max
        try:
            flow = self._flow
            zdot = None
            if flow is not None and z_reset is not None:
                um = u_m + 0.0
                if not (self._all_plausible(z_reset, (t_s,), um) and len(z_reset) == flow.n):
                    return self._bad_input(u_m)
                z_target, zdot = flow.at(z_reset, um, t_s)
            if self._segway:
                p, v, th, om = x
                zp, zv, zth, zom = z_target
                um = u_m + 0.0
                # One sum of squares is below PLAUSIBLE_ABS^2 whenever every entry is plausible, and
                # inf or nan when one is not finite (um - um is nan for a non-finite u_m); only
                # when it is not does the exact per-entry check run.
                ss = (p * p + v * v + th * th + om * om + zp * zp + zv * zv + zth * zth + zom * zom
                      + (um - um))
                if not ss < _PLAUSIBLE_SQ and not self._all_plausible(x, z_target, um):
                    return self._bad_input(u_m)
                zd = _NO_ZDOT if zdot is None else zdot
                h, lfh, lgh = segway_lie(p, v, th, om, zp, zv, zth, zom, zd[0], zd[1], zd[2], zd[3],
                                         self._half_c2, self._wts)
            else:
                um = u_m + 0.0
                if not self._all_plausible(x, z_target, um):
                    return self._bad_input(u_m)
                h, lfh, lgh = self._generic_lie(x, z_target, zdot)
            if self._mode_code == _OFF:
                return self._passthrough(um, h)
            e_slack, b = qp_coefficients(h, lfh, lgh, um, self._mode_code, *self._demand)
            t0 = _perf()
            sol = self._solve(lgh, e_slack, b, -u_max - um, u_max - um, self._s_hi, self._w, self._q)
            dt = _perf() - t0
            u_l = sol[0]
            u = um + u_l
            if not (u - u == 0.0):
                return self._fallback(um, h, dt)
            if u > u_max:
                u = u_max
            elif u < -u_max:
                u = -u_max
            return _new(ControlResult, (u, u_l, um, h, sol[1], sol[2], dt))
        except Exception:  # noqa: BLE001 - step() must never raise; the caller sees FALLBACK
            return self._fallback_any(u_m)

    def _all_plausible(self, x: Sequence[float], z: Sequence[float], um: float) -> bool:
        """Every state and target entry finite and below PLAUSIBLE_ABS in magnitude, u_m finite."""
        try:
            return all(abs(float(v)) < PLAUSIBLE_ABS for v in (*x, *z)) and _isfinite(um)
        except (TypeError, ValueError):
            return False

    def _generic_lie(
        self, x: Sequence[float], z: Sequence[float], zdot: Sequence[float] | None
    ) -> tuple[float, float, float]:
        xa = np.asarray(x, dtype=float)
        err = xa - np.asarray(z, dtype=float)
        werr = np.broadcast_to(np.asarray(self._wts), err.shape) * err if len(self._wts) == err.size else err
        h = self._half_c2 - 0.5 * float(werr @ err)
        drift = np.asarray(self.model.f(xa), dtype=float)
        if zdot is not None:
            drift = drift - np.asarray(zdot, dtype=float)
        lfh = -float(werr @ drift)
        lgh = -float(werr @ np.asarray(self.model.g(xa), dtype=float).reshape(-1))
        return h, lfh, lgh

    def _clip(self, um: float) -> float:
        u_max = self._u_max
        if not _isfinite(um):
            return 0.0
        return min(max(um, -u_max), u_max)

    def _passthrough(self, um: float, h: float) -> ControlResult:
        return ControlResult(self._clip(um), 0.0, um, h, 0.0, SOLVED, 0.0)

    def _bad_input(self, u_m: Any) -> ControlResult:
        try:
            um = float(u_m)
        except (TypeError, ValueError):
            um = math.nan
        return ControlResult(self._clip(um), 0.0, um, math.nan, 0.0, BAD_INPUT, 0.0)

    def _fallback(self, um: float, h: float, dt: float) -> ControlResult:
        return ControlResult(self._clip(um), 0.0, um, h, 0.0, FALLBACK, dt)

    def _fallback_any(self, u_m: Any) -> ControlResult:
        try:
            um = float(u_m)
        except (TypeError, ValueError):
            um = math.nan
        status = FALLBACK if _isfinite(um) else BAD_INPUT
        return ControlResult(self._clip(um), 0.0, um, math.nan, 0.0, status, 0.0)
