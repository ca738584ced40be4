"""The fixed-time guarantee of one period, read off the controller's recorded status (ROS-free).

Period ``i`` covers ``[(i-1)T, iT)``; its samples are the controller's statuses of steps
``(i-1)n .. in-1`` (``n = T/dt``), each with ``h_j``, the slack ``δ_j``, ``u_j`` and the QP's status.
The sign convention is :mod:`fxts_controller.fxt_qp`'s: with ``V = -h`` outside ``C_i`` the QP's
constraint at a sample is ``V' <= δ e/|h| V - α V^γ1 - α V^γ2`` where ``e = max(|h|, ε)`` is the
slack's coefficient (``ε = slack_floor c²/2``; the paper's ``ε = 0``), ``γ1,2 = 1 ± 1/μ``.

The theorem (the paper's Theorem 2 with Assumption 3, in Garg & Panagou's fixed-time form):
if on ``[(i-1)T, iT)`` the fixed-time condition holds with ``δ(t)/(2α) <= ρ`` and ``V((i-1)T)`` lies
where the comparison system below reaches 0 within ``T``, then ``h_i(x(iT)) >= 0``, i.e.
``||x(iT) - z_i||_W <= c`` and (``W >= I``) ``||x(iT) - z_i|| <= c``. Its premises, as checked
on the discrete-time run (every check is at the samples; between two samples the input is held
and nothing is checked, so a period can meet every premise and still miss: that is reported as
``violated`` with the premise ``sampled_data``):

==================  ===============================================================================
premise             inequality checked
==================  ===============================================================================
``fxt_mode``        the controller ran the fixed-time condition (mode ``fxt``): the exponential
                    baseline and ``off`` carry no fixed-time guarantee (first sample)
``plan_feasible``   the plan made at ``(i-1)T`` that set ``z_i`` was feasible (its target lies in
                    ``X_T ⊖ C`` and ``x((i-1)T)`` within ``d`` of it: the theorem's setting) (first sample)
``status_recorded`` a status for every one of the ``n`` samples (first missing step)
``settling_time``   ``τ(V_0, min(ρ_max, r̄)) <= T``: :func:`settling_time_bound` of ``V_0 = max(0, -h_0)``
                    at the first sample and ``ρ_max = max_j δ_j/(2α)`` over the samples with
                    ``h_j < 0``, capped at Assumption 3's ``r̄`` (a larger ``ρ_max`` fails
                    ``assumption3`` at its own step) (first sample)
``qp_solved``       ``qp_status_j = SOLVED``: the sampled condition holds with ``δ_j`` inside the input
                    bound (``RELAXED`` means it could not; fallbacks applied no QP at all)
``paper_relaxation`` ``δ_j (max(|h_j|, ε) - |h_j|) = 0``: the slack relaxes by the paper's ``δ|h|``
                    (a floor ``ε > 0`` relaxes by ``δε`` where ``|h| < ε``: inside ``C_i`` that breaks
                    the CBF invariance argument, outside it the fixed-time one)
``assumption3``     ``δ_j / (2α) <= r̄`` at every sample with ``h_j < 0`` (Assumption 3; inside ``C_i``
                    the power terms vanish and ``δ`` is only the CBF condition's gain)
``unsaturated``     ``|u_j| < u_max (1 - 1e-9)``: the input kept a margin (at the bound the condition
                    holds, if at all, only through the slack, with no authority left for the
                    gap between samples)
==================  ===============================================================================

The class of a period: ``guaranteed`` when every premise held and the return condition
``||x(iT) - z_i|| <= c`` was met; ``observed`` when it was met although a premise failed;
``violated`` when it was not met (or the period has no target or boundary state). The failed
premise reported is the earliest by step; ties go in the order of the table.

Settling time, exactly. With ``y = V^(1/μ)`` the condition gives ``y' <= -(α/μ) q(y)``,
``q(y) = y² - 2ρy + 1`` (``ρ = δ/(2α)``), so by comparison ``V`` reaches 0 within
``τ = (μ/α) ∫_0^{y_0} dy / q(y)`` when ``q > 0`` on ``[0, y_0]`` (always for ``ρ < 1``; for ``ρ >= 1``
only below the smaller root ``ρ - √(ρ²-1)``, else there is no bound). This is the bound the
paper's Definition 3 simplifies: for ``ρ < r`` it is ``<= μπ/(α√(1-r²))`` (the π branch), for
``ρ <= 1`` and ``y_0 <= k`` it is ``<= μk/(α(1-k))`` (the k branch). Note that Definition 3 as
stated gives the k branch for ``r <= ρ < 1`` on the whole space; the integral shows that it holds
there only for ``y_0 <= k`` (at ``ρ = 0.9`` and ``y_0 = 1.34`` the exact bound is 1.8 s, not 0.2 s).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fxts_analysis.scenarios import Numbers, Scenario

__all__ = ["CLASSES", "PREMISES", "Premises", "settling_time_bound", "settling_integral"]

CLASSES = ("guaranteed", "observed", "violated")
PREMISES = ("fxt_mode", "plan_feasible", "status_recorded", "settling_time", "qp_solved", "paper_relaxation",
            "assumption3", "unsaturated")
"""The premises in the order of the module docstring's table (ties at one step go in this order)."""
SAMPLED_DATA = "sampled_data"
"""Not a premise: every premise held at the samples, yet the return condition failed."""
NO_TARGET = "no_target"
"""Not a premise: the period has no target or no boundary state, so nothing can be judged."""
U_SAT_TOL = 1e-9
QP_SOLVED = 0
"""``ControllerStatus.QP_SOLVED``."""


def settling_integral(y0: float, rho: float) -> float:
    """``∫_0^{y0} dy / (y² - 2ρy + 1)`` for ``y0 >= 0``, ``ρ >= 0`` (``inf`` where the integrand's
    denominator has a root in ``[0, y0]``)."""
    if y0 <= 0.0:
        return 0.0
    if abs(rho - 1.0) < 1e-9:
        return y0 / (1.0 - y0) if y0 < 1.0 else math.inf
    if rho < 1.0:
        s = math.sqrt(1.0 - rho * rho)
        return (math.atan((y0 - rho) / s) + math.atan(rho / s)) / s
    root = math.sqrt(rho * rho - 1.0)
    a, b = rho - root, rho + root  # a b = 1, a < 1 < b
    if y0 >= a:
        return math.inf
    return math.log(a * (b - y0) / (b * (a - y0))) / (b - a)


def settling_time_bound(v0: float, rho: float, alpha: float, mu: float) -> float:
    """Worst-case time for ``V`` to reach 0 from ``v0`` under ``V' <= 2αρV - αV^(1+1/μ) - αV^(1-1/μ)``
    (s; ``inf``: the comparison system does not reach 0, ``v0`` is outside its domain)."""
    if v0 <= 0.0:
        return 0.0
    return mu / alpha * settling_integral(v0 ** (1.0 / mu), max(0.0, rho))


@dataclass(frozen=True)
class Premises:
    """What the premises are checked against: the controller's fixed-time parameters.

    Build it from the controller's settings (:meth:`from_settings`), a scenario
    (:meth:`from_scenario`), a run directory's ``params.yaml`` (:meth:`from_params_file`), or, when
    nothing else is known, from the controller's defaults at the scenario's numbers
    (:meth:`from_numbers`).
    """

    mode: str
    """The controller's mode: ``fxt``, ``exponential`` or ``off``."""
    alpha: float
    """``α`` (1/s) as the controller used it (its rule, divided by its time margin)."""
    mu: float
    k: float
    r: float
    r_bar: float
    """Assumption 3's bound on ``δ/(2α)`` for the controller's (weighted) barrier."""
    slack_floor: float
    """``ε`` (absolute, units of ``h``): the slack's coefficient is ``max(|h|, ε)``; 0 is the paper."""
    u_max: float
    period_s: float
    reference: str = "target"
    """The barrier's reference (``target``: the paper's ``z_i``; ``moving``: the plan's ``z(t)``)."""
    alpha_rule: str = "matlab"
    time_margin: float = 1.0

    @property
    def definition3_bound_s(self) -> float:
        """The paper's worst-case bound ``max(μk/(α(1-k)), μπ/(α√(1-r²)))`` (s)."""
        return max(self.mu * self.k / (self.alpha * (1.0 - self.k)),
                   self.mu * math.pi / (self.alpha * math.sqrt(1.0 - self.r * self.r)))

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "definition3_bound_s": self.definition3_bound_s}

    @classmethod
    def from_settings(cls, settings: Any) -> Premises:
        """From a :class:`fxts_controller.controller_settings.ControllerSettings`."""
        p = settings.fxt
        return cls(mode=str(settings.mode), alpha=float(p.alpha), mu=float(p.mu), k=float(p.k), r=float(p.r),
                   r_bar=float(settings.r_bar), slack_floor=float(settings.slack_floor) * 0.5 * p.c * p.c,
                   u_max=float(settings.u_max), period_s=float(p.period_s), reference=str(settings.reference),
                   alpha_rule=str(p.alpha_rule), time_margin=float(p.time_margin))

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> Premises:
        """From the controller's parameter values (its ROS parameter names, every one present)."""
        from fxts_controller.parameters import settings_from  # noqa: PLC0415

        return cls.from_settings(settings_from(values))

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Premises:
        node = "fxts_controller"
        return cls.from_values({**scenario.defaults[node], **scenario.params[node]})

    @classmethod
    def from_params_file(cls, path: str | Path) -> Premises:
        """From a run directory's ``params.yaml`` (a scenario file ``--scenario`` accepts)."""
        from fxts_analysis.scenarios import load  # noqa: PLC0415

        return cls.from_scenario(load(str(path)))

    @classmethod
    def from_numbers(cls, numbers: Numbers) -> Premises:
        """The controller's defaults at the scenario's ``T``, ``c``, ``d``, ``u_max`` and mode (what a
        run with no other controller parameter ran with)."""
        from fxts_controller.controller_settings import ControllerSettings  # noqa: PLC0415
        from fxts_controller.fxt_params import FxtParams  # noqa: PLC0415

        settings = ControllerSettings(mode=numbers.controller_mode, u_max=numbers.u_max,
                                      fxt=FxtParams(period_s=numbers.period_s, c=numbers.c, d=numbers.d))
        return cls.from_settings(settings)

    @classmethod
    def for_run(cls, run_dir: str | Path, numbers: Numbers) -> Premises:
        """From ``run_dir/params.yaml`` when it is there and reads, else :meth:`from_numbers`."""
        path = Path(run_dir) / "params.yaml"
        if path.is_file():
            try:
                return cls.from_params_file(path)
            except (ValueError, OSError):
                pass
        return cls.from_numbers(numbers)
