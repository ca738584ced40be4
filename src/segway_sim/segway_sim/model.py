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
from fxts_kernels.segway import dynamics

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

# Physical constants of the model (dimensionless coefficients of the published equations).
_D1 = 24.7  # v' denominator: cos(theta) - 24.7
_D2 = 24.7  # omega' denominator: cos(theta)^2 - 24.7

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
