"""Fixed-step integration of the Segway with the input held over each step (zero-order hold)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from segway_sim.model import dynamics

__all__ = ["rk4_step", "simulate"]

FloatArray = npt.NDArray[np.float64]
State = tuple[float, float, float, float]


def rk4_step(x: State, u: float, dt: float) -> State:
    """One classical Runge-Kutta step of length ``dt`` (s) with the voltage ``u`` (V) held.

    Works on plain floats: at 10 kHz the numpy call overhead would dominate a 4-state step.
    """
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


def simulate(x0: Sequence[float], inputs: Sequence[float], dt: float) -> FloatArray:
    """Integrate from ``x0`` with ``inputs[k]`` held on step k; returns states, shape (len+1, 4)."""
    out = np.empty((len(inputs) + 1, 4))
    x: State = (float(x0[0]), float(x0[1]), float(x0[2]), float(x0[3]))
    out[0] = x
    for k, u in enumerate(inputs):
        x = rk4_step(x, float(u), dt)
        out[k + 1] = x
    return out
