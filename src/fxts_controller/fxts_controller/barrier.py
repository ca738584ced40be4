"""The period's barrier ``h_i(x) = c^2/2 - e'We/2`` (``e = x - z_i``) and its Lie derivatives.

``W = diag(weights)`` with every weight ``>= 1`` (``W >= I``); ``weights=None`` is the paper's
``W = I``. Because ``e'e <= e'We``, ``{h >= 0}`` lies inside the Euclidean ball ``||e|| <= c``:
reaching it implies the paper's ``||x - z_i|| <= c`` (a strengthening, never a relaxation).

Plain floats: for ``n = 4`` the unrolled expressions take 0.7 us against 4 us for the numpy
equivalent (numpy's per-call overhead dominates) and 1.5 us for a generic ``zip`` loop, which
is kept for other state dimensions.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["barrier", "lie_derivatives"]


def barrier(x: Sequence[float], z: Sequence[float], c: float, weights: Sequence[float] | None = None) -> float:
    """``h = 0.5 c^2 - 0.5 e'We``; ``h >= 0`` inside the ellipsoid ``e'We <= c^2`` (the ball if ``W = I``)."""
    if weights is not None:
        acc = 0.0
        for xi, zi, wi in zip(x, z, weights, strict=True):
            e = xi - zi
            acc += wi * e * e
        return 0.5 * (c * c - acc)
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
    x: Sequence[float],
    z: Sequence[float],
    f_x: Sequence[float],
    g_x: Sequence[float],
    weights: Sequence[float] | None = None,
) -> tuple[float, float]:
    """``(L_f h, L_g h) = (-(x - z)'W f(x), -(x - z)'W g(x))`` for a constant target ``z``."""
    if weights is not None:
        lf = 0.0
        lg = 0.0
        for xi, zi, fi, gi, wi in zip(x, z, f_x, g_x, weights, strict=True):
            e = wi * (xi - zi)
            lf -= e * fi
            lg -= e * gi
        return lf, lg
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
