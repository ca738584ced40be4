"""The MPC's settings: horizon, sets, weights and the deviations from the paper, validated once.

What each setting means in the problem is in :mod:`fxts_planner.mpc` (and docs/method.md section 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from fxts_planner.errors import ConfigError

__all__ = ["MpcSettings"]

FloatArray = npt.NDArray[np.float64]

_TERMINALS = ("origin", "none")
_BACKENDS = ("cvxpy", "clarabel")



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


