"""The period's barrier ``h_i(x) = c^2/2 - ||x - z_i||^2/2`` and its Lie derivatives.

Plain floats: for ``n = 4`` the unrolled expressions take 0.7 us against 4 us for the numpy
equivalent (numpy's per-call overhead dominates) and 1.5 us for a generic ``zip`` loop, which
is kept for other state dimensions.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["barrier", "lie_derivatives"]


def barrier(x: Sequence[float], z: Sequence[float], c: float) -> float:
    """``h = 0.5 c^2 - 0.5 ||x - z||^2``; ``h >= 0`` inside the ball ``C`` of radius ``c``."""
    if len(x) == 4:
        e0 = x[0] - z[0]
        e1 = x[1] - z[1]
        e2 = x[2] - z[2]
        e3 = x[3] - z[3]
        return 0.5 * (c * c - (e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3))
    acc = 0.0
    for xi, zi in zip(x, z, strict=True):
        e = xi - zi
        acc += e * e
    return 0.5 * (c * c - acc)


def lie_derivatives(
    x: Sequence[float], z: Sequence[float], f_x: Sequence[float], g_x: Sequence[float]
) -> tuple[float, float]:
    """``(L_f h, L_g h) = (-(x - z).f(x), -(x - z).g(x))`` for a constant target ``z``."""
    if len(x) == 4:
        e0 = x[0] - z[0]
        e1 = x[1] - z[1]
        e2 = x[2] - z[2]
        e3 = x[3] - z[3]
        return (
            -(e0 * f_x[0] + e1 * f_x[1] + e2 * f_x[2] + e3 * f_x[3]),
            -(e0 * g_x[0] + e1 * g_x[1] + e2 * g_x[2] + e3 * g_x[3]),
        )
    lf = 0.0
    lg = 0.0
    for xi, zi, fi, gi in zip(x, z, f_x, g_x, strict=True):
        e = xi - zi
        lf -= e * fi
        lg -= e * gi
    return lf, lg
