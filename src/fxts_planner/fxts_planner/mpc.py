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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from segway_sim.model import zoh

from fxts_planner.errors import ConfigError
from fxts_planner.status import INFEASIBLE, OPTIMAL, SHIFTED

__all__ = ["MpcPlanner", "MpcSettings", "Plan", "plan_violation", "shifted_sequence"]

FloatArray = npt.NDArray[np.float64]

_TERMINALS = ("origin", "none")
_BACKENDS = ("cvxpy", "clarabel")

# Clarabel options shared by both backends. One iterative-refinement step per KKT solve instead
# of up to ten: on 1,000 random starts it changed no status and no cost by more than 1e-9
# (relative) and cut the solve time by about a fifth; switching refinement off entirely made
# 60 % of the solves end AlmostSolved or InsufficientProgress (the weights span 1e-5..2e3).
_CLARABEL_OPTIONS: dict[str, object] = {"iterative_refinement_max_iter": 1}

# Tolerance on constraint residuals when a shifted plan is re-checked: above the solver's own
# feasibility tolerance (1e-8, relative), far below any physically meaningful distance.
_CHECK_TOL = 1e-6


def _floats(name: str, value: object) -> tuple[float, ...]:
    try:
        out = tuple(float(e) for e in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        msg = f"{name} must be a sequence of numbers, got {value!r}"
        raise ConfigError(msg) from None
    return out


@dataclass(frozen=True)
class MpcSettings:
    """Settings of the high-level planner (defaults: the paper's scenario 1 and MATLAB tuning).

    Sequences are stored as tuples of floats (lists are accepted, e.g. from ROS parameters).
    The object validates itself on construction and raises :class:`ConfigError`.
    """

    period_s: float = 0.2
    """Planner period ``T`` in seconds (also the zero-order-hold step); must be > 0."""

    horizon: int = 25
    """Horizon ``N`` (number of steps); integer >= 1."""

    c: float = 0.005
    """Radius of the ball ``C`` (reset tolerance and the box shrink), in state units; 0 < c < d."""

    d: float = 0.6
    """Radius of the ball ``D`` (per-period excursion bound); the reference moves at most
    ``d - c`` per step."""

    x_t_bounds: tuple[float, ...] = (10.0, 5.0, 0.3, 10.0 * math.pi)
    """Half-widths of the box ``X_T`` (m, m/s, rad, rad/s for the Segway); each > c."""

    um_max: float = 15.0
    """Bound on the planner's input, ``|v_k| <= um_max`` (V for the Segway); > 0."""

    q_diag: tuple[float, ...] = (10.0, 1e-3, 1e-5, 1e-5)
    """Diagonal of the stage state weight ``Q``; entries >= 0."""

    r: float = 1e-3
    """Stage input weight ``R`` (scalar, one input); >= 0."""

    qf_diag: tuple[float, ...] = (1000.0, 1000.0, 1000.0, 2000.0)
    """Diagonal of the terminal weight ``Qf``; entries >= 0."""

    terminal: Literal["origin", "none"] = "origin"
    """Terminal set: ``"origin"`` imposes ``z_N = 0`` (the paper's ``X_F = {0}``), ``"none"``
    drops it (the MATLAB reference) and keeps only the terminal cost."""

    backend: Literal["cvxpy", "clarabel"] = "clarabel"
    """``"clarabel"``: Clarabel's own API, ``b`` updated in place (the faster, see bench/);
    ``"cvxpy"``: a DPP cvxpy problem solved with Clarabel."""

    reset_weight: float = 0.0
    """DEVIATION from the paper when > 0: adds ``reset_weight * ||z_0 - x||^2`` to the cost; >= 0.
    0 (default) is the paper's problem."""

    reset_weight_c2: float = 0.0
    """DEVIATION from the paper when > 0: the reset weight in units of ``1/c^2``; >= 0, 0 (default) is the paper.

    The weight applied is :attr:`total_reset_weight` ``= reset_weight + reset_weight_c2 / c^2``.
    The dimensionless ``w c^2`` is what decides whether the reset sits inside the cone (measured:
    0.55 closes scenario 1, ``c = 0.005``, and keeps scenario 2, ``c = 0.04``, where the absolute
    ``2.2e4`` loses it; docs/reproduction.md), so one value serves both scenarios. The robust
    profile uses 10, with the controller's moving-reference barrier.
    """

    reset_radius: float | None = None
    """DEVIATION from the paper when < c: the reset cone ``||z_0 - x|| <= reset_radius``;
    0 <= reset_radius <= c. None (default) is the paper's ``c``."""

    def __post_init__(self) -> None:
        """Coerce sequences to tuples of floats and validate."""
        for name in ("x_t_bounds", "q_diag", "qf_diag"):
            object.__setattr__(self, name, _floats(name, getattr(self, name)))
        self.validate()

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first parameter that breaks its rule."""
        scalars = {"period_s": self.period_s, "c": self.c, "d": self.d, "um_max": self.um_max, "r": self.r}
        for name, value in scalars.items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                msg = f"{name} must be a finite number, got {value!r}"
                raise ConfigError(msg)
        if not self.period_s > 0.0:
            msg = f"period_s must be > 0, got {self.period_s}"
            raise ConfigError(msg)
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            msg = f"horizon must be an integer >= 1, got {self.horizon!r}"
            raise ConfigError(msg)
        if not 0.0 < self.c < self.d:
            msg = f"c and d must satisfy 0 < c < d, got c={self.c}, d={self.d}"
            raise ConfigError(msg)
        if not all(math.isfinite(w) and w > self.c for w in self.x_t_bounds):
            msg = f"x_t_bounds must be finite half-widths > c={self.c} (X_T shrunk by c must be non-empty), got {self.x_t_bounds}"
            raise ConfigError(msg)
        if not self.um_max > 0.0:
            msg = f"um_max must be > 0, got {self.um_max}"
            raise ConfigError(msg)
        n = len(self.x_t_bounds)
        for name, diag in (("q_diag", self.q_diag), ("qf_diag", self.qf_diag)):
            if len(diag) != n:
                msg = f"{name} must have one entry per state ({n}, as x_t_bounds), got {len(diag)}"
                raise ConfigError(msg)
            if not all(math.isfinite(w) and w >= 0.0 for w in diag):
                msg = f"{name} must be finite and >= 0 (a PSD diagonal weight), got {diag}"
                raise ConfigError(msg)
        if not self.r >= 0.0:
            msg = f"r must be >= 0 (a PSD weight), got {self.r}"
            raise ConfigError(msg)
        if self.terminal not in _TERMINALS:
            msg = f"terminal must be one of {_TERMINALS}, got {self.terminal!r}"
            raise ConfigError(msg)
        if self.backend not in _BACKENDS:
            msg = f"backend must be one of {_BACKENDS}, got {self.backend!r}"
            raise ConfigError(msg)
        w = self.reset_weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0.0:
            msg = f"reset_weight must be a finite number >= 0, got {w!r}"
            raise ConfigError(msg)
        w2 = self.reset_weight_c2
        if isinstance(w2, bool) or not isinstance(w2, (int, float)) or not math.isfinite(w2) or w2 < 0.0:
            msg = f"reset_weight_c2 must be a finite number >= 0, got {w2!r}"
            raise ConfigError(msg)
        rr = self.reset_radius
        if rr is not None and (isinstance(rr, bool) or not isinstance(rr, (int, float)) or not math.isfinite(rr)
                               or not 0.0 <= rr <= self.c):
            msg = f"reset_radius must be None or a number in [0, c={self.c}], got {rr!r}"
            raise ConfigError(msg)

    @property
    def total_reset_weight(self) -> float:
        """The weight of ``||z_0 - x||^2`` in the cost: ``reset_weight + reset_weight_c2 / c^2`` (0: the paper)."""
        return float(self.reset_weight) + float(self.reset_weight_c2) / (self.c * self.c)

    @property
    def reset_tol(self) -> float:
        """Radius of the reset cone: ``reset_radius`` if set, else ``c`` (the paper)."""
        return self.c if self.reset_radius is None else float(self.reset_radius)

    @property
    def box(self) -> FloatArray:
        """Half-widths of ``X_T (-) C``: the box ``X_T`` shrunk by ``c`` on every side."""
        return np.asarray(self.x_t_bounds) - self.c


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


class _ClarabelBackend:
    """The SOCP in Clarabel's conic form ``A x + s = b, s in K``, built once.

    Variables ``x = [z_0..z_{N-1}, (z_N), v_0..v_{N-1}]``; with ``terminal="origin"`` the
    terminal state is substituted by its value 0 instead of being a variable pinned by an
    equality (fewer rows, and the large ``Qf`` entries, which multiply a zero, leave ``P``).
    Rows, in cone order: zero cone (dynamics), non-negative cone (state box, input bound),
    second-order cones (reset, then the N rate cones). A solve rewrites the n entries of ``b``
    that hold the measured state, in place.
    """

    def __init__(self, s: MpcSettings, abar: FloatArray, bbar: FloatArray) -> None:
        n, horizon = abar.shape[0], s.horizon
        n_free = horizon if s.terminal == "origin" else horizon + 1  # z_k that are variables
        nz = n_free * n
        nvar = nz + horizon
        self._n, self._horizon, self._nz, self._n_free = n, horizon, nz, n_free
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        rhs: list[float] = []

        def put(row: int, k: int, block: FloatArray) -> None:
            # Add block (n x n, or n-vector as a diagonal) at the rows row.. and the columns of z_k.
            if k >= n_free:
                return  # z_N = 0 substituted
            for i in range(n):
                for j in range(n):
                    if block[i, j] != 0.0:
                        rows.append(row + i)
                        cols.append(k * n + j)
                        vals.append(float(block[i, j]))

        eye = np.eye(n)
        # Zero cone: Abar z_k - z_{k+1} + Bbar v_k = 0.
        for k in range(horizon):
            r0 = len(rhs)
            put(r0, k, abar)
            put(r0, k + 1, -eye)
            for i in range(n):
                if bbar[i] != 0.0:
                    rows.append(r0 + i)
                    cols.append(nz + k)
                    vals.append(float(bbar[i]))
            rhs += [0.0] * n
        n_zero = len(rhs)
        # Non-negative cone: +-z_k <= box (every z_k that is a variable), +-v_k <= um_max.
        for sign in (1.0, -1.0):
            for k in range(n_free):
                put(len(rhs), k, sign * eye)
                rhs += list(s.box)
        for sign in (1.0, -1.0):
            for k in range(horizon):
                rows.append(len(rhs))
                cols.append(nz + k)
                vals.append(sign)
                rhs.append(s.um_max)
        n_nonneg = len(rhs) - n_zero
        # Reset cone: s = (c, x - z_0), i.e. A rows (0, I at z_0), b = (c, x).
        self._x_index = np.arange(n) + len(rhs) + 1
        put(len(rhs) + 1, 0, eye)
        rhs += [s.reset_tol] + [0.0] * n
        # Rate cones: s = (d - c, z_{k+1} - z_k), i.e. A rows (0, I at z_k - I at z_{k+1}).
        for k in range(horizon):
            r0 = len(rhs)
            put(r0 + 1, k, eye)
            put(r0 + 1, k + 1, -eye)
            rhs += [s.d - s.c] + [0.0] * n
        a_mat = sp.csc_matrix((vals, (rows, cols)), shape=(len(rhs), nvar))
        # Clarabel minimises 1/2 x' P x + q' x: P = 2 blkdiag(Q.., (Qf), R..) gives the paper's
        # cost. reset_weight w adds w ||z_0 - x||^2 = w z_0'z_0 - 2 w x'z_0 + const: 2 w I on the
        # z_0 block of P (fixed) and q_{z_0} = -2 w x (rewritten per solve).
        weights = [np.tile(s.q_diag, horizon)] + ([np.asarray(s.qf_diag)] if n_free > horizon else [])
        p_diag = 2.0 * np.concatenate([*weights, np.full(horizon, s.r)])
        p_diag[:n] += 2.0 * s.total_reset_weight
        p_mat = sp.diags(p_diag, format="csc")
        self._reset_weight = s.total_reset_weight
        self._q_index = np.arange(n)
        cones = [
            clarabel.ZeroConeT(n_zero),
            clarabel.NonnegativeConeT(n_nonneg),
            *[clarabel.SecondOrderConeT(n + 1) for _ in range(horizon + 1)],
        ]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        # In-place updates of b need the problem exactly as given: no presolve, no zero dropping.
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        for key, value in _CLARABEL_OPTIONS.items():
            setattr(settings, key, value)
        self._solver = clarabel.DefaultSolver(p_mat, np.zeros(nvar), a_mat, np.asarray(rhs), cones, settings)
        if not self._solver.is_data_update_allowed():
            msg = "Clarabel refuses in-place data updates with these settings"
            raise RuntimeError(msg)

    def solve(self, x: FloatArray) -> tuple[bool, str, FloatArray, FloatArray]:
        if self._reset_weight > 0.0:
            self._solver.update(b=(self._x_index, x), q=(self._q_index, -2.0 * self._reset_weight * x))
        else:
            self._solver.update(b=(self._x_index, x))
        sol = self._solver.solve()
        ok = sol.status == clarabel.SolverStatus.Solved
        sx = np.asarray(sol.x)
        z = np.zeros((self._horizon + 1, self._n))
        z[: self._n_free] = sx[: self._nz].reshape(self._n_free, self._n)
        return ok, f"Clarabel status {sol.status}", z, sx[self._nz :]


class _CvxpyBackend:
    """The SOCP as a DPP cvxpy problem; the measured state is a Parameter, compiled once."""

    def __init__(self, s: MpcSettings, abar: FloatArray, bbar: FloatArray) -> None:
        import cvxpy as cp  # noqa: PLC0415 - about a second of imports, paid only by this backend

        self._cp = cp
        n, horizon = abar.shape[0], s.horizon
        self._x = cp.Parameter(n, name="x_measured")
        z = cp.Variable((horizon + 1, n), name="z")
        v = cp.Variable(horizon, name="v")
        sq, sqf = np.sqrt(s.q_diag), np.sqrt(s.qf_diag)
        cost = (
            cp.sum_squares(z[:-1] @ np.diag(sq))
            + s.r * cp.sum_squares(v)
            + cp.sum_squares(cp.multiply(sqf, z[-1]))
        )
        if s.total_reset_weight > 0.0:  # DEVIATION (off by default): the reset's distance is paid for
            cost = cost + s.total_reset_weight * cp.sum_squares(z[0] - self._x)
        cons = [
            z[1:] == z[:-1] @ abar.T + cp.reshape(v, (horizon, 1), order="C") @ bbar.reshape(1, n),
            cp.norm(z[1:] - z[:-1], 2, axis=1) <= s.d - s.c,
            cp.abs(z) <= np.tile(s.box, (horizon + 1, 1)),
            cp.abs(v) <= s.um_max,
            cp.norm(z[0] - self._x, 2) <= s.reset_tol,
        ]
        if s.terminal == "origin":
            cons.append(z[-1] == 0)
        self._prob = cp.Problem(cp.Minimize(cost), cons)
        if not self._prob.is_dcp(dpp=True):
            msg = "the cvxpy MPC problem is not DPP"
            raise RuntimeError(msg)
        self._z, self._v = z, v
        self._shape = (horizon + 1, n)
        # Compile now so that the first period does not pay for canonicalisation.
        self.solve(np.zeros(n))

    def solve(self, x: FloatArray) -> tuple[bool, str, FloatArray, FloatArray]:
        cp = self._cp
        self._x.value = x
        try:
            self._prob.solve(solver=cp.CLARABEL, **_CLARABEL_OPTIONS)
        except cp.SolverError as exc:
            return False, f"cvxpy solver error: {exc}", np.full(self._shape, np.nan), np.full(self._shape[0] - 1, np.nan)
        status = self._prob.status
        if status != cp.OPTIMAL or self._z.value is None or self._v.value is None:
            return False, f"cvxpy status {status}", np.full(self._shape, np.nan), np.full(self._shape[0] - 1, np.nan)
        return True, f"cvxpy status {status}", np.asarray(self._z.value), np.asarray(self._v.value)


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
        backend = _ClarabelBackend if settings.backend == "clarabel" else _CvxpyBackend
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
