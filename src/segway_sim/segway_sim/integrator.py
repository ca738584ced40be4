"""Fixed-step integration of the Segway with the input held over each step (zero-order hold).

:func:`rk4_step` is the kernel :func:`fxts_kernels.segway.rk4_step`: compiled where numba is installed
(loaded from the on-disk cache when this module is imported, so the plant's first step pays nothing),
else the same function in Python, bit-identical. Its ``x`` is a tuple of four floats (numba refuses
another type with ``TypeError`` rather than compiling for it); ``u`` and ``dt`` are floats.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from fxts_kernels import jit, segway

__all__ = ["rk4_step", "simulate"]

FloatArray = npt.NDArray[np.float64]
State = tuple[float, float, float, float]

rk4_step = jit.compiled(segway.rk4_step)
"""``rk4_step(x, u, dt) -> x'``: one classical Runge-Kutta step of length ``dt`` (s) with the voltage
``u`` (V) held, on plain floats (at 10 kHz the numpy call overhead would dominate a 4-state step)."""


def simulate(x0: Sequence[float], inputs: Sequence[float], dt: float) -> FloatArray:
    """Integrate from ``x0`` with ``inputs[k]`` held on step k; returns states, shape (len+1, 4)."""
    out = np.empty((len(inputs) + 1, 4))
    x: State = (float(x0[0]), float(x0[1]), float(x0[2]), float(x0[3]))
    out[0] = x
    for k, u in enumerate(inputs):
        x = rk4_step(x, float(u), dt)
        out[k + 1] = x
    return out
