"""The planner's reference inside a period, ``z(t)``, for a barrier on the moving reference.

Between resets the reference obeys ``z' = A z + B u_m`` with ``u_m`` held (the planner's linear
model, zero-order hold), so from the reset ``z(0) = z_reset``::

    z(t) = e^{A t} z_reset + (int_0^t e^{A s} ds) B u_m,      z'(t) = A z(t) + B u_m,

and ``z(T)`` is the period's target ``z_i``. :class:`ReferenceFlow` evaluates both in closed form
through the eigen-decomposition ``A = V diag(lam) V^-1`` (complex modes allowed): per call ``n``
complex exponentials and two ``n x n`` products on plain floats, a few microseconds, so the
10 kHz loop can afford it. A defective or badly conditioned ``A`` is refused at construction.
The decomposition is made here, once; the per-step evaluation is the kernel
:func:`fxts_kernels.segway.reference_flow`, which the controller's compiled step runs as well.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from fxts_kernels.segway import EXP_SAFE, PLAUSIBLE_ABS, flow_tables, reference_flow

from fxts_controller.errors import ConfigError

__all__ = ["ReferenceFlow"]

_MAX_COND = 1e8  # condition number of V above which the modal form loses too many digits
_ZERO_EIG = 1e-12  # |lam| below this: the mode's integral is t (the limit of (e^{lam t} - 1)/lam)


class ReferenceFlow:
    """``z(t)`` and ``z'(t)`` of ``z' = A z + B u`` from ``z(0)`` with ``u`` held (see the module docstring)."""

    def __init__(self, a: npt.ArrayLike, b: npt.ArrayLike) -> None:
        """``a``: (n, n) continuous-time state matrix; ``b``: (n,) input vector (one input)."""
        am = np.asarray(a, dtype=float)
        bv = np.asarray(b, dtype=float).reshape(-1)
        n = am.shape[0]
        if am.shape != (n, n) or bv.shape != (n,) or not (np.all(np.isfinite(am)) and np.all(np.isfinite(bv))):
            msg = f"the reference model needs a finite (n, n) A and (n,) B, got {am.shape} and {bv.shape}"
            raise ConfigError(msg)
        lam, vec = np.linalg.eig(am)
        cond = np.linalg.cond(vec)
        if not np.isfinite(cond) or cond > _MAX_COND:
            msg = f"the reference model's A is not (well) diagonalisable (cond(V) = {cond:.3g})"
            raise ConfigError(msg)
        vinv = np.linalg.inv(vec)
        self.n = n
        lams = [complex(v) for v in lam]
        self._modal, self._real = flow_tables(
            lams, [[complex(vec[i, j]) for j in range(n)] for i in range(n)],
            [[complex(vinv[i, j]) for j in range(n)] for i in range(n)], [complex(v) for v in vinv @ bv],
            [[float(am[i, j]) for j in range(n)] for i in range(n)], [float(v) for v in bv],
            [abs(v) > _ZERO_EIG for v in lams])
        fastest = max(abs(v.real) for v in lams)
        self.t_max = min(PLAUSIBLE_ABS, EXP_SAFE / fastest) if fastest > 0.0 else PLAUSIBLE_ABS
        """The largest ``|t|`` :meth:`at` is asked for: beyond it ``e^{lam t}`` nears double precision's range."""

    @property
    def tables(self) -> tuple[list[list[complex]], list[list[float]]]:
        """``(modal, real)``: what :func:`fxts_kernels.segway.reference_flow` reads (plain Python lists)."""
        return self._modal, self._real

    def at(self, z_reset: Sequence[float], u_m: float, t_s: float) -> tuple[list[float], list[float]]:
        """``(z(t), z'(t))`` at ``t = t_s`` seconds after the reset ``z_reset`` under ``u_m``."""
        z = [0.0] * self.n
        zdot = [0.0] * self.n
        reference_flow(z_reset, u_m, t_s, self._modal, self._real, z, zdot)
        return z, zdot
