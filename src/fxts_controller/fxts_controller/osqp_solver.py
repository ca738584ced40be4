"""The low-level QP of :mod:`fxts_controller.fxt_qp` in OSQP: a cross-check and a drop-in solver.

The problem is set up once with a fixed sparsity (``A`` rows ``[a e]``, ``[1 0]``, ``[0 1]``);
each call only updates ``q``, ``l``, ``u`` and the values of ``A``, warm-started. Infeasibility
is decided before the solve, exactly, from the largest value ``a u + e s`` takes over the box;
the least-violating point (status ``RELAXED``) is then the same QP with each variable that moves
``a u + e s`` pinned at its maximising bound and the linear row dropped.
"""

from __future__ import annotations

import math

import numpy as np
import osqp
import scipy.sparse as sp

from fxts_controller.fxt_qp import QpSolution, max_constraint_value
from fxts_controller.status import FALLBACK, RELAXED, SOLVED

__all__ = ["OsqpQpSolver"]

_OSQP_INF = 1e30
_ACCEPTED = (int(osqp.SolverStatus.OSQP_SOLVED),)


class OsqpQpSolver:
    """``min 0.5 u^2 + 0.5 w s^2 + q s`` s.t. box and ``a u + e s >= b``, solved by OSQP."""

    def __init__(self, *, eps: float = 1e-9, max_iter: int = 20000) -> None:
        """Set the problem up once; ``eps`` is both ``eps_abs`` and ``eps_rel``."""
        self._p_data = np.array([1.0, 1.0])
        p_mat = sp.csc_matrix((self._p_data, np.array([0, 1]), np.array([0, 1, 2])), shape=(2, 2))
        # Column-major data of [[a, e], [1, 0], [0, 1]]; the explicit pattern survives a = 0.
        self._a_data = np.array([1.0, 1.0, 1.0, 1.0])
        a_mat = sp.csc_matrix(
            (self._a_data.copy(), np.array([0, 1, 0, 2]), np.array([0, 2, 4])), shape=(3, 2)
        )
        self._q = np.zeros(2)
        self._l = np.array([0.0, -1.0, 0.0])
        self._u = np.array([_OSQP_INF, 1.0, _OSQP_INF])
        self._w = 1.0
        self._solver = osqp.OSQP()
        self._solver.setup(
            p_mat,
            self._q,
            a_mat,
            self._l,
            self._u,
            eps_abs=eps,
            eps_rel=eps,
            eps_prim_inf=1e-12,
            eps_dual_inf=1e-12,
            polishing=True,
            polish_refine_iter=10,
            warm_starting=True,
            max_iter=max_iter,
            verbose=False,
        )
        self.last_status_val = 0
        """OSQP's ``info.status_val`` of the last solve (for diagnostics)."""

    def solve(
        self, a: float, e: float, b: float, u_lo: float, u_hi: float, s_hi: float, w: float, q: float
    ) -> QpSolution:
        """Same arguments and result as :func:`fxts_controller.fxt_qp.solve_closed_form`.

        Status ``FALLBACK`` (with ``u = s = nan``) if OSQP does not report ``solved``.
        """
        status = SOLVED
        lo_u = u_lo
        hi_u = u_hi
        lo_s = 0.0
        hi_s = s_hi
        if b > max_constraint_value(a, e, u_lo, u_hi, s_hi):
            # Least-violating point: pin each variable that moves a u + e s at its maximising
            # bound and let OSQP minimise the cost over what is left (a = 0 or e = 0).
            status = RELAXED
            b = -_OSQP_INF
            if a > 0.0:
                lo_u = u_hi
            elif a < 0.0:
                hi_u = u_lo
            if e > 0.0:
                lo_s = s_hi
        if w != self._w:
            self._p_data[1] = w
            self._solver.update(Px=self._p_data)
            self._w = w
        self._q[1] = q
        self._l[0] = b
        self._l[1] = lo_u
        self._u[1] = hi_u
        self._l[2] = lo_s
        self._u[2] = min(hi_s, _OSQP_INF)
        self._a_data[0] = a
        self._a_data[2] = e
        self._solver.update(q=self._q, l=self._l, u=self._u, Ax=self._a_data)
        res = self._solver.solve(raise_error=False)
        self.last_status_val = int(res.info.status_val)
        if self.last_status_val not in _ACCEPTED:
            return QpSolution(math.nan, math.nan, FALLBACK)
        u = float(res.x[0])
        s = float(res.x[1])
        # Project the solver's tolerance-level excursions back into the box.
        u = min(max(u, u_lo), u_hi)
        s = min(max(s, 0.0), s_hi)
        return QpSolution(u, s, status)
