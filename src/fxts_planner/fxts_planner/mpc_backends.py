"""The MPC's second-order cone program built once for a solver: Clarabel's own API, or cvxpy (DPP).

Both hold the problem of :mod:`fxts_planner.mpc` with the measured state as the only thing a solve
changes; ``solve(x)`` returns ``(ok, reason, z, v)``.
"""

from __future__ import annotations

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from fxts_planner.mpc_settings import MpcSettings

__all__ = ["BACKENDS"]

FloatArray = npt.NDArray[np.float64]

# Clarabel options shared by both backends. One iterative-refinement step per KKT solve instead
# of up to ten: on 1,000 random starts it changed no status and no cost by more than 1e-9
# (relative) and cut the solve time by about a fifth; switching refinement off entirely made
# 60 % of the solves end AlmostSolved or InsufficientProgress (the weights span 1e-5..2e3).
_CLARABEL_OPTIONS: dict[str, object] = {"iterative_refinement_max_iter": 1}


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


BACKENDS = {"clarabel": _ClarabelBackend, "cvxpy": _CvxpyBackend}
"""``MpcSettings.backend`` -> the class that builds and solves the problem."""
