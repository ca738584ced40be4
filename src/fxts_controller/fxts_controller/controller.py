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

The step itself is the kernel :func:`fxts_kernels.segway.control_target` (or ``control_moving``): for
the Segway with the closed-form QP, :meth:`LowLevelController.step` puts its arguments in the kernel's
types (tuples of four floats, floats), makes one call and names the answer. Where numba is installed
that call is compiled (bit-identical, and faster from Python however the call is counted:
docs/performance.md); ``compiled=False`` or ``FXTS_KERNELS=python`` runs the same functions in Python.
The OSQP solver and models other than the Segway run the same steps in Python, around the kernels' pieces.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from fxts_kernels import jit
from fxts_kernels import segway as kernels
from fxts_kernels.segway import OFF, plausible, qp_coefficients, segway_lie
from segway_sim.model import SegwayModel

from fxts_controller.controller_settings import MODES, PLAUSIBLE_ABS, ControllerSettings
from fxts_controller.errors import ConfigError
from fxts_controller.reference import ReferenceFlow
from fxts_controller.status import BAD_INPUT, FALLBACK, SOLVED

__all__ = ["MODES", "MODE_CODES", "PLAUSIBLE_ABS", "ControlResult", "ControllerSettings", "LowLevelController", "preload"]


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
    """Wall time of the QP solve (s); for the kernel's step, of the whole step it makes (0 when no QP ran)."""


_new = tuple.__new__
_isfinite = math.isfinite
_perf = time.perf_counter

MODE_CODES = {"fxt": kernels.FXT, "exponential": kernels.EXPONENTIAL, "off": kernels.OFF}
"""``mode`` as the integer the kernels take."""


_NO_ZDOT = (0.0, 0.0, 0.0, 0.0)  # subtracting 0.0 is exact: the end-point barrier is unchanged


def preload() -> bool:
    """Load the compiled control steps now (numba, then its cache; a compile if the kernels changed), so that
    building a :class:`LowLevelController` later waits for nothing; whether they are compiled here.

    The controller node calls it when it is built, before it offers its lifecycle services: its
    configure is then answered at once, as the launcher expects (within 5 s).
    """
    if not jit.available():
        return False
    jit.compiled(kernels.control_target)
    jit.compiled(kernels.control_moving)
    return True


def _four(v: Sequence[float]) -> tuple[float, ...]:
    """A sequence as the kernels' tuple (an array's ``tolist`` makes Python floats in one call, not four numpy scalars)."""
    return tuple(v.tolist()) if v.__class__ is np.ndarray else tuple(v)  # type: ignore[attr-defined]


class LowLevelController:
    """Barrier-QP low-level controller; ``step`` never raises and always returns a bounded ``u``."""

    def __init__(self, settings: ControllerSettings | None = None, model: Any = None, *,
                 compiled: bool | None = None) -> None:
        """Validate ``settings`` and precompute the constants of the hot path.

        ``model`` needs ``f(x)`` and ``g(x)`` (arrays, shape (n,)); the default, a
        :class:`segway_sim.model.SegwayModel`, runs the kernels. ``compiled``: their compiled versions
        (``True``; refused where numba is not available or the kernels do not cover the settings), the
        plain Python ones (``False``), or compiled where available (``None``, the default).
        """
        self.settings = (settings if settings is not None else ControllerSettings()).validate()
        self.model = model if model is not None else SegwayModel()
        s = self.settings
        p = s.fxt
        self._mode_code = MODE_CODES[s.mode]
        self._off = self._mode_code == OFF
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
            self._solve = kernels.solve_closed_form
        covered = self._segway and s.solver == "closed_form"
        self._law = kernels.law(
            mode=self._mode_code, u_max=self._u_max, half_c2=self._half_c2, weights=self._wts, alpha=p.alpha,
            gamma1=p.gamma1, gamma2=p.gamma2, lam=s.exp_rate, h_floor=self._demand[4], s_hi=self._s_hi,
            w=self._w, q=self._q, t_max=self._flow.t_max if self._flow is not None else PLAUSIBLE_ABS,
        ) if covered else ()
        """The kernels' constants (:func:`fxts_kernels.segway.law`)."""
        if compiled and not covered:
            msg = "the compiled step covers the Segway with the closed-form QP only (not solver=osqp or another model)"
            raise ConfigError(msg)
        if compiled and not jit.available():
            msg = "compiled=True, but numba is not available here (not installed, or FXTS_KERNELS=python)"
            raise ConfigError(msg)
        self.compiled = covered and (jit.available() if compiled is None else compiled)
        """Whether :meth:`step` runs the compiled kernels."""
        self._target: Any = None
        self._moving: Any = None
        if covered:
            if self.compiled:
                self._target = jit.compiled(kernels.control_target)
                self._moving = jit.compiled(kernels.control_moving) if self._flow is not None else None
                self._law_arg, self._modal_arg, self._real_arg = self.tables
            else:
                self._target = kernels.control_target
                self._moving = kernels.control_moving if self._flow is not None else None
                self._law_arg = self._law
                self._modal_arg, self._real_arg = self._flow.tables if self._flow is not None else ([], [])

    @property
    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(law, modal, real)`` as the compiled kernels take them (:func:`fxts_kernels.segway.law`, and the
        moving reference's tables of :func:`~fxts_kernels.segway.flow_tables`, empty for the target barrier)."""
        modal, real = self._flow.tables if self._flow is not None else ([], [])
        n = len(modal)
        return (np.array(self._law, dtype=np.float64), np.array(modal, dtype=np.complex128).reshape(n, 2 * n + 2),
                np.array(real, dtype=np.float64).reshape(n, n + 2))

    @property
    def moving(self) -> bool:
        """Whether the barrier is on the plan's moving reference (``reference="moving"``)."""
        return self._flow is not None

    def step(
        self, x: Sequence[float], z_target: Sequence[float], u_m: float,
        z_reset: Sequence[float] | None = None, t_s: float = 0.0,
    ) -> ControlResult:
        """One tick: state ``x``, the period's target ``z_i``, the planner's input ``u_m`` (V).

        With ``reference="moving"``, ``z_reset`` (the plan's reset ``z_{i|i}``) and ``t_s`` (s since
        the plan's boundary) give the barrier's moving reference; without ``z_reset`` the target is
        used. Both are ignored with ``reference="target"``.
        """
        if self._target is None:
            return self._step_python(x, z_target, u_m, z_reset, t_s)
        # The kernels take tuples of four floats and floats: a tuple passes as it is (numba converts
        # integers and numpy floats and refuses anything else with TypeError, where the plain function
        # fails too: step() answers both alike), an array is converted in one call.
        try:
            um = u_m + 0.0  # a number (a string would pass float())
            if um.__class__ is not float:
                um = float(um)
            xs = x if x.__class__ is tuple else _four(x)
            if z_reset is not None and self._moving is not None:
                try:
                    zr = z_reset if z_reset.__class__ is tuple else _four(z_reset)
                    ts = t_s if t_s.__class__ is float else float(t_s)
                    bad = len(zr) != 4
                except (TypeError, ValueError):  # not numbers: not a reference
                    bad = True
                if bad:
                    return self._bad_input(u_m)
                t0 = _perf()
                out = self._moving(xs, zr, um, ts, self._law_arg, self._modal_arg, self._real_arg)
            else:
                zs = z_target if z_target.__class__ is tuple else _four(z_target)
                t0 = _perf()
                out = self._target(xs, zs, um, self._law_arg)
            dt = _perf() - t0
        except Exception:  # noqa: BLE001 - step() must never raise; the caller sees FALLBACK
            return self._fallback_any(u_m)
        if self._off or out[5] == BAD_INPUT:
            dt = 0.0
        return _new(ControlResult, out + (dt,))

    def _step_python(
        self, x: Sequence[float], z_target: Sequence[float], u_m: float, z_reset: Sequence[float] | None,
        t_s: float,
    ) -> ControlResult:
        """The step for what the kernels' step does not cover (the OSQP solver, another model), from their parts."""
        u_max = self._u_max
        try:
            flow = self._flow
            zdot = None
            if flow is not None and z_reset is not None:
                um = u_m + 0.0
                if not (self._all_plausible(z_reset, (t_s,), um) and len(z_reset) == flow.n
                        and abs(float(t_s)) < flow.t_max):
                    return self._bad_input(u_m)
                z_target, zdot = flow.at(z_reset, um, t_s)
            if self._segway:
                p, v, th, om = x
                zp, zv, zth, zom = z_target
                um = u_m + 0.0
                if not plausible(p, v, th, om, zp, zv, zth, zom, um):
                    return self._bad_input(u_m)
                zd = _NO_ZDOT if zdot is None else zdot
                w0, w1, w2, w3 = self._wts
                h, lfh, lgh = segway_lie(p, v, th, om, zp, zv, zth, zom, zd[0], zd[1], zd[2], zd[3],
                                         self._half_c2, w0, w1, w2, w3)
            else:
                um = u_m + 0.0
                if not self._all_plausible(x, z_target, um):
                    return self._bad_input(u_m)
                h, lfh, lgh = self._generic_lie(x, z_target, zdot)
            if self._mode_code == OFF:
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
