"""Periodic-safety verdicts from a trajectory and its plans (ROS-free, shared by every report).

Definitions (docs/interfaces.md): period ``i`` covers ``[(i-1)T, iT)``; its target
``z_i = z^-(iT)`` is the ``z_target`` of the plan made at ``(i-1)T``; ``dist_i = ||x(iT) - z_i||``.
``X = X_T (+) D``: a state is in ``X`` when its Euclidean distance to the box ``X_T`` is <= d.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["U_TOL", "PeriodVerdict", "SafetyVerdict", "distance_to_box", "verdict"]

U_TOL = 1e-9
"""Relative tolerance of ``|u| <= u_max``: the saturation is exact up to rounding."""

FloatArray = npt.NDArray[np.float64]


def distance_to_box(x: FloatArray, half_widths: FloatArray) -> FloatArray:
    """Euclidean distance of each row of ``x`` to the centred box ``|x_j| <= half_widths_j``."""
    excess = np.maximum(np.abs(np.atleast_2d(x)) - half_widths, 0.0)
    return np.sqrt(np.sum(excess**2, axis=1))


@dataclass(frozen=True)
class PeriodVerdict:
    """One period's outcome (keys of summary.json ``periods``)."""

    i: int
    t: float
    dist_to_target: float
    x_in_XT: bool  # noqa: N815  (the contract's key)
    mpc_feasible: bool | None


@dataclass(frozen=True)
class SafetyVerdict:
    """The run's verdict (keys of summary.json)."""

    periodic_safety: bool
    max_dist_ratio: float
    max_abs_u: float
    left_safe_set: bool
    left_target_set: bool
    first_mpc_infeasible_period: int | None
    periods: list[PeriodVerdict]


def verdict(
    *,
    boundary_t: Sequence[float],
    boundary_x: FloatArray,
    targets: dict[int, FloatArray],
    feasible: dict[int, bool],
    x_all: FloatArray,
    u_all: FloatArray,
    x_t_bounds: Sequence[float],
    c: float,
    d: float,
    u_max: float,
) -> SafetyVerdict:
    """Judge a run.

    Args:
        boundary_t: ``iT`` for i = 0, 1, ... (the boundary states present in the run).
        boundary_x: ``x(iT)``, one row per entry of ``boundary_t``.
        targets: ``{i: z_target of the plan made at iT}``.
        feasible: ``{i: feasible flag of the plan made at iT}``.
        x_all: every state of the run (rows); ``u_all``: every applied input.
    """
    box = np.asarray(x_t_bounds, dtype=float)
    periods: list[PeriodVerdict] = []
    ratios: list[float] = []
    for i in range(1, len(boundary_t)):
        z = targets.get(i - 1)
        xi = boundary_x[i]
        dist = float(np.linalg.norm(xi - z)) if z is not None else float("nan")
        in_xt = bool(distance_to_box(xi, box)[0] == 0.0)
        periods.append(PeriodVerdict(i, float(boundary_t[i]), dist, in_xt, feasible.get(i)))
        ratios.append(dist / c)
    d_box = distance_to_box(x_all, box)
    left_safe = bool(np.any(d_box > d))
    left_target = bool(np.any(d_box > 0.0))
    max_abs_u = float(np.max(np.abs(u_all))) if len(u_all) else 0.0
    infeasible = sorted(i for i, ok in feasible.items() if not ok)
    finite = [r for r in ratios if np.isfinite(r)]  # a period without a target has no ratio
    max_ratio = float(np.max(finite)) if finite else float("nan")
    ok = (
        bool(periods)
        and all(np.isfinite(p.dist_to_target) and p.dist_to_target <= c for p in periods)
        and all(p.x_in_XT for p in periods)
        and not left_safe
        and max_abs_u <= u_max * (1.0 + U_TOL)
    )
    return SafetyVerdict(ok, max_ratio, max_abs_u, left_safe, left_target, infeasible[0] if infeasible else None, periods)
