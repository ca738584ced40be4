"""The nonlinear 4-state Segway model: the single source of the plant for the whole project.

State ``x = [p, v, theta, omega]`` (m, m/s, rad, rad/s), input ``u`` = motor voltage (V).
The equations are those of Gurriet et al. 2018 (Sec. IV.B) as used by Garg et al. 2021 (and
their MATLAB reference). The model is control affine, ``x' = f(x) + g(x) u``.

The equations themselves are :func:`dynamics`, written once in the kernel module
:func:`fxts_kernels.segway.dynamics` (the plant integrates them and the controller's barrier
evaluates them there, compiled where numba is installed) and read here: ``f(x)`` is ``dynamics``
at ``u = 0`` and ``g(x)`` its increase from ``u = 0`` to ``u = 1`` (both the very numbers the
controller's step uses); the Jacobians below are derived from them by hand and checked against
their finite differences (``tests/segway_sim/test_segway_model.py``).

Linearisation: :func:`linearization` differentiates the model at the origin. The authors'
MATLAB reference hard-codes ``B[1] = 12.8/23.7``; the exact Jacobian of ``g`` at 0 is
``(1.8 + 10.9)/23.7 = 12.7/23.7``. We use the exact value (the planner plans for the model the
plant integrates) and keep the MATLAB constants in :data:`MATLAB_A`, :data:`MATLAB_B` for
comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg
from fxts_kernels.segway import dynamics, jacobian_terms

__all__ = [
    "MATLAB_A",
    "MATLAB_B",
    "N_STATES",
    "STATE_NAMES",
    "SegwayModel",
    "dynamics",
    "f",
    "g",
    "jacobian_f",
    "jacobian_g",
    "jacobian_terms",
    "linearization",
    "zoh",
]

FloatArray = npt.NDArray[np.float64]

N_STATES = 4
STATE_NAMES = ("p", "v", "theta", "omega")

MATLAB_A = np.array(
    [
        [0.0, 1.0, 0.0, 0.0],
        [0.0, (11.5 + 68.4) / (-23.7), 9.8 / (-23.7), 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, (-58.8 - 234.5) / (-23.7), -208.3 / (-23.7), 0.0],
    ]
)
"""The authors' MATLAB ``A`` (``main.m``); equal to the exact Jacobian of ``f`` at 0."""

MATLAB_B = np.array([0.0, 12.8 / 23.7, 0.0, -47.9 / 23.7])
"""The authors' MATLAB ``B``; its second entry is 12.8/23.7, the exact value is 12.7/23.7."""


def f(x: FloatArray) -> FloatArray:
    """Drift ``f(x)`` of the control-affine model, shape (4,): :func:`dynamics` at ``u = 0``."""
    return np.array(dynamics(float(x[0]), float(x[1]), float(x[2]), float(x[3]), 0.0))


def g(x: FloatArray) -> FloatArray:
    """Input vector field ``g(x)`` of the control-affine model, shape (4,) (one input).

    :func:`dynamics` at ``u = 1`` less at ``u = 0``, the difference the controller's barrier takes
    (``fxts_kernels.segway.segway_lie``); at the origin it is ``(-1.8 - 10.9)/(1 - 24.7)`` and
    ``(9.3 + 38.6)/(1 - 24.7)`` exactly, the linearisation's ``B``.
    """
    p, v, th, om = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    f0 = dynamics(p, v, th, om, 0.0)
    f1 = dynamics(p, v, th, om, 1.0)
    return np.array([0.0, f1[1] - f0[1], 0.0, f1[3] - f0[3]])


def jacobian_f(x: FloatArray) -> FloatArray:
    """Exact Jacobian ``df/dx`` (4x4)."""
    f11, f12, f13, f31, f32, f33, _, _ = jacobian_terms(float(x[1]), float(x[2]), float(x[3]))
    jac = np.zeros((4, 4))
    jac[0, 1] = 1.0
    jac[2, 3] = 1.0
    jac[1, 1], jac[1, 2], jac[1, 3] = f11, f12, f13
    jac[3, 1], jac[3, 2], jac[3, 3] = f31, f32, f33
    return jac


def jacobian_g(x: FloatArray) -> FloatArray:
    """Exact Jacobian ``dg/dx`` (4x4); only the theta column is non-zero."""
    *_, g12, g32 = jacobian_terms(0.0, float(x[2]), 0.0)
    jac = np.zeros((4, 4))
    jac[1, 2] = g12
    jac[3, 2] = g32
    return jac


def linearization(x_eq: FloatArray | None = None, u_eq: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Exact linearisation ``(A, B)`` of the model at ``(x_eq, u_eq)`` (default: the origin).

    ``A = df/dx + dg/dx u_eq`` (4x4), ``B = g(x_eq)`` (shape (4,)).
    """
    x0 = np.zeros(N_STATES) if x_eq is None else np.asarray(x_eq, dtype=float)
    return jacobian_f(x0) + jacobian_g(x0) * u_eq, g(x0)


def zoh(a: FloatArray, b: FloatArray, period_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation over ``period_s``.

    Returns ``(Abar, Bbar)`` with ``Abar = e^{A T}`` and ``Bbar = int_0^T e^{A s} ds B``, from the
    matrix exponential of the augmented matrix ``[[A, B], [0, 0]] T`` (Van Loan).
    """
    if not (math.isfinite(period_s) and period_s > 0.0):
        msg = f"period_s must be finite and > 0, got {period_s}"
        raise ValueError(msg)
    a = np.asarray(a, dtype=float)
    b2 = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = b2.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b2
    e = scipy.linalg.expm(aug * period_s)
    bbar = e[:n, n:]
    return e[:n, :n], bbar.reshape(np.asarray(b).shape)


@dataclass(frozen=True)
class SegwayModel:
    """The Segway as a control-affine model object (what the controller and planner accept).

    Any object with ``f(x)``, ``g(x)`` and ``n_states`` can replace it.
    """

    n_states: int = N_STATES

    def f(self, x: FloatArray) -> FloatArray:
        """Drift vector field."""
        return f(x)

    def g(self, x: FloatArray) -> FloatArray:
        """Input vector field (single input)."""
        return g(x)

    def linearization(self) -> tuple[FloatArray, FloatArray]:
        """``(A, B)`` at the origin."""
        return linearization()
