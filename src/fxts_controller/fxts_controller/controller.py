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
from typing import Any, NamedTuple

import numpy as np
from segway_sim.model import SegwayModel, dynamics

from fxts_controller.controller_settings import MODES, PLAUSIBLE_ABS, ControllerSettings
from fxts_controller.errors import ConfigError
from fxts_controller.fxt_qp import solve_closed_form
from fxts_controller.reference import ReferenceFlow
from fxts_controller.status import BAD_INPUT, FALLBACK, SOLVED

__all__ = ["MODES", "PLAUSIBLE_ABS", "ControlResult", "ControllerSettings", "LowLevelController"]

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


_PLAUSIBLE_SQ = PLAUSIBLE_ABS * PLAUSIBLE_ABS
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
