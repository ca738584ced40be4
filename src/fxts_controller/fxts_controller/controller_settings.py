"""The low-level controller's settings: mode, input bound, fixed-time parameters, slack and barrier
choices, validated once (what each mode means is in :mod:`fxts_controller.controller`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fxts_kernels.segway import PLAUSIBLE_ABS

from fxts_controller.errors import ConfigError
from fxts_controller.fxt_params import FxtParams, r_bar_at

__all__ = ["MODES", "PLAUSIBLE_ABS", "REFERENCES", "SLACK_BOUNDS", "SOLVERS", "ControllerSettings"]

MODES = ("fxt", "exponential", "off")
REFERENCES = ("target", "moving")
SLACK_BOUNDS = ("none", "assumption3")
SOLVERS = ("closed_form", "osqp")


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of :class:`LowLevelController`; validated when the controller is built."""

    mode: str = "fxt"
    """``"fxt"``, ``"exponential"`` or ``"off"`` (see the module docstring)."""
    u_max: float = 25.0
    """Input bound (V): ``|u_m + u_l| <= u_max``."""
    fxt: FxtParams = field(default_factory=FxtParams)
    """Fixed-time parameters (``mu, k, r, T, c, d``, the alpha rule)."""
    w_delta: float = 1e-3
    """Quadratic slack weight ``w_delta > 0`` in ``0.5 w_delta delta^2``.

    Default ``1e-3`` (cheap slack), chosen by closed-loop measurement (docs/reproduction.md):
    the QP then meets the FxT demand with the input only where that is cheap and relaxes it
    (``delta |h|``) where the demand exceeds what ``|u| <= u_max`` and the relative degree allow.
    ``w_delta >= 1e-2`` saturates the input and makes the MPC infeasible at ``t = T`` in the
    paper's scenario 1. The paper leaves the weight open; the MATLAB reference uses 10.
    """
    c_delta: float = 0.0
    """Linear slack weight ``c_delta >= 0`` (the paper's ``c``; the MATLAB reference's 10).

    Default 0: any ``c_delta >= 1`` with the cheap quadratic weight behaves like an expensive
    slack (scenario 1 ratio 3.9, MPC infeasible at ``T``; docs/reproduction.md).
    """
    slack_bound: str = "none"
    """``"none"`` (``delta_max = inf``) or ``"assumption3"`` (``delta_max = 2 alpha r_bar``)."""
    exp_rate_rule: str | float = "matched"
    """Exponential rate ``lambda`` (1/s): a positive float, or ``"matched"``.

    ``"matched"``: ``lambda = alpha (V_max^(gamma1-1) + V_max^(gamma2-1))``, ``V_max = (d^2-c^2)/2``,
    so that at the edge of ``D_i`` both conditions demand the same decay ``V' <= -lambda V``;
    inside, the fixed-time one demands more (``V^(gamma2-1)`` grows as ``V -> 0``). The rule is
    stated before any comparison and is not tuned against either method.
    """
    barrier_weights: tuple[float, ...] = (10.0, 1.0, 10.0, 1.0)
    """Diagonal of ``W`` in ``h = c^2/2 - e'We/2`` (one entry per state, each ``>= 1``).

    ``W >= I`` makes ``{h >= 0}`` a subset of the paper's ball ``||x - z_i|| <= c``, so reaching
    it is a valid strengthening of the paper's condition; ``(1, 1, 1, 1)`` is the paper's ``h``.
    Default ``(10, 1, 10, 1)``: weight 10 on the position and pitch errors, the two states the
    input does not reach at first order (``g`` has no ``p``, ``theta`` component) and the ones the
    MPC's active reset cone leaves the error in (about 0.9 c along ``p``). Chosen by closed-loop
    measurement against the paper's ``I`` and the MATLAB ``(1, 10, 10, 10)``
    (docs/reproduction.md); it is a strengthening, so every guarantee of the paper's ``h`` holds.
    """
    reference: str = "target"
    """What the barrier measures the error to: ``"target"`` (default, the paper) or ``"moving"``.

    ``"target"``: ``e = x - z_i``, the period's end point, constant over the period (the paper's
    ``h_i``). ``"moving"``: a DEVIATION, ``e = x - z(t)`` with ``z(t)`` the planner's own
    reference inside the period (:class:`fxts_controller.reference.ReferenceFlow`: from the reset
    ``z(0) = z_reset`` under ``z' = A z + B u_m``, ``A, B`` the model's linearisation at 0, the
    planner's), and ``L_f h = -e'W (f(x) - z'(t))``. Since ``z(T) = z_i``, ``h >= 0`` at ``t = T`` is
    still the paper's ``||x(iT) - z_i|| <= c``. Why: the end point is up to ``d - c`` away at the
    start of a period, and the fixed-time demand then drives ``x`` straight at it, across the
    reference's own path; the moving reference starts next to ``x`` (the reset) and the barrier
    only has to absorb the model error along the way (docs/reproduction.md, section 6). A step
    without ``z_reset`` (the node's stale-reference case) uses the target.
    """
    slack_floor: float = 0.0
    """DEVIATION from the paper when > 0: the slack enters as ``delta max(|h|, eps)``, ``eps = slack_floor c^2/2``.

    ``>= 0``; 0 (default) is the paper's ``delta |h|``. The robust profile uses 10.

    Why (sampled-data regularisation). The QP's solution is ``u_l = lam L_g h`` with
    ``lam = b / (L_g h^2 + |h|^2 / w_delta)`` while the constraint is active: the slack's
    coefficient ``|h|`` is the only thing that keeps the gain finite where ``L_g h`` crosses 0,
    which on the Segway it does whenever the error turns through the ``p``, ``theta`` plane
    (``g`` has no ``p``, ``theta`` entries). As ``h -> 0-`` that coefficient vanishes: the
    gradient of the constraint in the decision variables, ``(L_g h, |h|)``, is no longer bounded
    away from zero, the regularity condition under which a QP controller is Lipschitz (Morris,
    Powell and Ames, "Continuity and smoothness properties of nonlinear optimization-based
    feedback controllers", IEEE CDC 2015). A sampled-data barrier argument needs exactly that
    Lipschitz constant to bound what happens between samples (Breeden, Garg and Panagou,
    "Control barrier functions in sampled-data systems", IEEE L-CSS 6, 2022): with the paper's
    coefficient no finite inter-sample margin exists near ``h = 0``, and under the 10 kHz hold the
    input chatters between about +-7 and +-25 V (docs/reproduction.md). A margin on the demand
    cannot fix a gain that is unbounded, so the regularisation is on the gain: with the floor
    ``eps`` the peak gain is bounded by ``sqrt(w_delta) / (2 eps)`` per unit of ``b``, and near
    ``C_i`` the relaxation becomes the constant-coefficient one of the relaxed CLF-QP (Ames,
    Galloway, Sreenath and Grizzle, "Rapidly exponentially stabilizing control Lyapunov
    functions and hybrid zero dynamics", IEEE TAC 2014). Chosen over a smoothed power term
    (``|h|^gamma2`` has an unbounded slope too, but the measured chattering sits at ``|h|`` of
    0.1 to 1.5 ``c^2/2``, where that slope is finite) and over a hold-off inside ``C_i`` (the
    chattering is outside it).

    What is kept. Where ``|h| >= eps`` the condition is the paper's exactly, so the fixed-time
    argument (Definition 3, ``rho = delta/(2 alpha)``) holds there unchanged; inside the band
    ``|h| < eps`` the slack relaxes by at most ``delta eps``, and an expensive slack
    (``delta* ~ 0``, the fixed-time theorem's setting) is not changed at all.
    """
    solver: str = "closed_form"
    """``"closed_form"`` (:func:`~fxts_controller.fxt_qp.solve_closed_form`) or ``"osqp"``."""

    def validate(self) -> ControllerSettings:
        """Raise :class:`ConfigError` naming the first violated rule; return ``self``."""
        if self.mode not in MODES:
            msg = f"controller.mode must be one of {MODES} (got {self.mode!r})"
            raise ConfigError(msg)
        if not 0.0 < self.u_max < math.inf:
            msg = f"controller.u_max must be finite and > 0 (got {self.u_max!r})"
            raise ConfigError(msg)
        if not isinstance(self.fxt, FxtParams):
            msg = f"controller.fxt must be an FxtParams (got {type(self.fxt).__name__})"
            raise ConfigError(msg)
        self.fxt.validate()
        if not 0.0 < self.w_delta < math.inf:
            msg = f"controller.w_delta must be finite and > 0 (got {self.w_delta!r})"
            raise ConfigError(msg)
        if not 0.0 <= self.c_delta < math.inf:
            msg = f"controller.c_delta must be finite and >= 0 (got {self.c_delta!r})"
            raise ConfigError(msg)
        if self.slack_bound not in SLACK_BOUNDS:
            msg = f"controller.slack_bound must be one of {SLACK_BOUNDS} (got {self.slack_bound!r})"
            raise ConfigError(msg)
        rule = self.exp_rate_rule
        if isinstance(rule, str):
            if rule != "matched":
                msg = f"controller.exp_rate_rule must be 'matched' or a float > 0 (got {rule!r})"
                raise ConfigError(msg)
        elif isinstance(rule, bool) or not isinstance(rule, (int, float)) or not 0.0 < rule < math.inf:
            msg = f"controller.exp_rate_rule must be 'matched' or a float > 0 (got {rule!r})"
            raise ConfigError(msg)
        w = self.barrier_weights
        try:
            w_ok = len(w) >= 1 and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) and 1.0 <= v < math.inf for v in w
            )
        except TypeError:
            w_ok = False
        if not w_ok:
            msg = f"controller.barrier_weights must be a sequence of finite numbers >= 1 (W >= I) (got {w!r})"
            raise ConfigError(msg)
        if self.reference not in REFERENCES:
            msg = f"controller.reference must be one of {REFERENCES} (got {self.reference!r})"
            raise ConfigError(msg)
        floor = self.slack_floor
        if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not 0.0 <= floor < math.inf:
            msg = f"controller.slack_floor must be a finite number >= 0 (got {floor!r})"
            raise ConfigError(msg)
        if self.solver not in SOLVERS:
            msg = f"controller.solver must be one of {SOLVERS} (got {self.solver!r})"
            raise ConfigError(msg)
        return self

    @property
    def v_max(self) -> float:
        """Largest ``V = -h`` on ``D_i`` for the weighted barrier: ``(max(W) d^2 - c^2)/2``.

        With ``W = I`` this is the paper's ``(d^2 - c^2)/2`` (:attr:`FxtParams.v_max`); with a
        weighted barrier ``V`` on the edge of ``D_i`` reaches ``max(W) d^2/2 - c^2/2`` along the
        most weighted axis, and every quantity defined on the edge of ``D_i`` (the matched
        exponential rate, Assumption 3's ``r_bar``) must use that value.
        """
        p = self.fxt
        return 0.5 * (max(self.barrier_weights) * p.d * p.d - p.c * p.c)

    @property
    def exp_rate(self) -> float:
        """The exponential baseline's ``lambda`` (1/s) by :attr:`exp_rate_rule`."""
        if isinstance(self.exp_rate_rule, str):
            p = self.fxt
            v_max = self.v_max
            return p.alpha * (v_max ** (p.gamma1 - 1.0) + v_max ** (p.gamma2 - 1.0))
        return float(self.exp_rate_rule)

    @property
    def r_bar(self) -> float:
        """Assumption 3's bound on ``delta/(2 alpha)`` for this (possibly weighted) barrier."""
        return r_bar_at(self.fxt.mu, self.fxt.k, self.v_max)

    @property
    def delta_max(self) -> float:
        """Slack bound (1/s): ``inf`` or Assumption 3's ``2 alpha r_bar`` (both modes)."""
        if self.slack_bound == "assumption3":
            return 2.0 * self.fxt.alpha * self.r_bar
        return math.inf
