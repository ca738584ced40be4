"""Fixed-time (FxT) barrier parameters of Garg et al. 2021 and the quantities derived from them.

Notation of docs/method.md section 3: ``mu > 1``, ``gamma1 = 1 + 1/mu``,
``gamma2 = 1 - 1/mu``, ``0 < k < 1``, ``0 < r < 1``, period ``T``, radii ``0 < c < d``.
For ``V' <= delta V - alpha V^gamma1 - alpha V^gamma2`` (Garg & Panagou) the ratio
``rho = delta / (2 alpha)`` decides the domain of attraction and the settling-time bound
(the paper's Definition 3, implemented in :func:`fxt_domain`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from fxts_controller.errors import ConfigError

__all__ = [
    "ALPHA_RULES",
    "FxtDomain",
    "FxtParams",
    "alpha_matlab",
    "alpha_paper",
    "fxt_domain",
    "fxt_time_bound",
    "r_bar",
    "r_bar_at",
]

ALPHA_RULES = ("paper", "matlab")


def alpha_paper(mu: float, k: float, r: float, period_s: float) -> float:
    """The paper's gain ``max(mu k / ((1-k) T), mu pi / (T sqrt(1-r^2)))`` (1/s).

    Both branches of :func:`fxt_time_bound` are then ``<= T``.
    """
    return max(mu * k / ((1.0 - k) * period_s), mu * math.pi / (period_s * math.sqrt(1.0 - r * r)))


def alpha_matlab(mu: float, k: float, period_s: float) -> float:
    """The MATLAB reference's gain ``mu k / ((1-k) T)`` (1/s); only the ``rho >= r`` branch is <= T."""
    return mu * k / ((1.0 - k) * period_s)


def r_bar(mu: float, k: float, c: float, d: float) -> float:
    """Assumption 3's bound on ``delta/(2 alpha)``: ``s/(2k) + k/(2s)``, ``s = ((d^2-c^2)/2)^(1/mu)``.

    ``s^mu = (d^2 - c^2)/2`` is ``V = -h`` on the edge of ``D_i``. Note ``r_bar >= 1`` always, and
    ``rho = r_bar`` puts the edge of ``D_i`` exactly on the boundary of the domain of attraction
    only when ``s <= k``; for ``s > k`` (the paper's scenario 1: ``s = 0.424 > k = 0.33``) the
    domain at ``rho = r_bar`` is smaller than ``D_i`` (see :func:`fxt_domain`).
    """
    return r_bar_at(mu, k, 0.5 * (d * d - c * c))


def r_bar_at(mu: float, k: float, v_max: float) -> float:
    """Assumption 3's bound for a barrier whose ``V = -h`` reaches ``v_max`` on the edge of ``D_i``.

    ``s = v_max^(1/mu)``; :func:`r_bar` is the paper's unweighted case ``v_max = (d^2-c^2)/2``.
    """
    s = v_max ** (1.0 / mu)
    return s / (2.0 * k) + k / (2.0 * s)


def fxt_time_bound(mu: float, k: float, r: float, alpha: float) -> float:
    """Worst-case settling-time bound ``max(mu k/(alpha(1-k)), mu pi/(alpha sqrt(1-r^2)))`` (s)."""
    return max(mu * k / (alpha * (1.0 - k)), mu * math.pi / (alpha * math.sqrt(1.0 - r * r)))


class FxtDomain(NamedTuple):
    """Domain of attraction and settling-time bound for one slack value (Definition 3)."""

    h_min: float
    """The domain is ``{h >= h_min}``; ``-inf`` means the whole space."""
    settling_time_s: float
    """Settling-time bound (s) of the branch selected by ``rho``."""
    rho: float
    """``delta / (2 alpha)``."""


def fxt_domain(*, mu: float, k: float, r: float, alpha: float, delta: float) -> FxtDomain:
    """Definition 3 of the paper for ``V' <= delta V - alpha V^gamma1 - alpha V^gamma2``, ``V = -h``.

    With ``rho = delta/(2 alpha)``: the whole space if ``rho < 1``, else
    ``h >= -k^mu (rho - sqrt(rho^2 - 1))^mu``; settling time ``mu pi/(alpha sqrt(1-r^2))`` if
    ``rho < r``, else ``mu k/(alpha (1-k))``.
    """
    rho = delta / (2.0 * alpha)
    if rho < 1.0:
        h_min = -math.inf
    else:
        h_min = -(k ** mu) * (rho - math.sqrt(rho * rho - 1.0)) ** mu
    if rho < r:
        t_s = mu * math.pi / (alpha * math.sqrt(1.0 - r * r))
    else:
        t_s = mu * k / (alpha * (1.0 - k))
    return FxtDomain(h_min=h_min, settling_time_s=t_s, rho=rho)


@dataclass(frozen=True)
class FxtParams:
    """Parameters of the fixed-time barrier condition; call :meth:`validate` before use."""

    mu: float = 2.0
    """Exponent parameter ``mu > 1``; ``gamma1 = 1 + 1/mu``, ``gamma2 = 1 - 1/mu``."""
    k: float = 0.33
    """Domain/time trade-off ``0 < k < 1`` of Garg & Panagou's bound."""
    r: float = 0.5
    """Slack ratio threshold ``0 < r < 1`` (typewriter r): ``rho < r`` selects the pi branch."""
    period_s: float = 0.2
    """Planner period ``T`` (s): the low level must reach ``C_i`` within it."""
    c: float = 0.005
    """Radius of the target ball ``C_i`` (state units, unweighted Euclidean norm)."""
    d: float = 0.6
    """Radius of the tracking tube ``D_i``; ``0 < c < d``."""
    alpha_rule: str = "matlab"
    """``"paper"`` (:func:`alpha_paper`) or ``"matlab"`` (:func:`alpha_matlab`, the default).

    Default ``"matlab"``, ``alpha = mu k/((1-k) T)`` (4.93 /s in scenario 1): its settling bound
    ``mu k/(alpha(1-k)) = T`` is the ``rho >= r`` branch, the one that applies whenever the slack
    is active (``rho = delta/(2 alpha) >= r``), which it is outside ``C_i`` with a cheap slack.
    The paper's rule adds the ``rho < r`` branch ``mu pi/(T sqrt(1-r^2))`` (36.3 /s), a demand the
    25 V input cannot meet: measured, it saturates ``u`` and the MPC is infeasible at ``t = T``.
    """
    time_margin: float = 1.0
    """In ``(0, 1]``: ``alpha`` is divided by it, so the settling bound is ``time_margin * T``.

    The bound is a worst case for the continuous-time closed loop; a margin below 1 leaves room
    for the sampled (zero-order-hold) implementation and model error.
    """

    def validate(self) -> FxtParams:
        """Raise :class:`ConfigError` naming the first violated rule; return ``self``."""
        rules = (
            (self.mu > 1.0, "fxt.mu must be > 1", self.mu),
            (0.0 < self.k < 1.0, "fxt.k must be in (0, 1)", self.k),
            (0.0 < self.r < 1.0, "fxt.r must be in (0, 1)", self.r),
            (0.0 < self.period_s < math.inf, "fxt.period_s must be finite and > 0", self.period_s),
            (0.0 < self.c < math.inf, "fxt.c must be finite and > 0", self.c),
            (self.c < self.d < math.inf, "fxt.d must be finite and > fxt.c", self.d),
            (0.0 < self.time_margin <= 1.0, "fxt.time_margin must be in (0, 1]", self.time_margin),
        )
        for ok, rule, value in rules:
            if not ok:
                msg = f"{rule} (got {value!r})"
                raise ConfigError(msg)
        if self.alpha_rule not in ALPHA_RULES:
            msg = f"fxt.alpha_rule must be one of {ALPHA_RULES} (got {self.alpha_rule!r})"
            raise ConfigError(msg)
        return self

    @property
    def gamma1(self) -> float:
        """``1 + 1/mu`` (> 1)."""
        return 1.0 + 1.0 / self.mu

    @property
    def gamma2(self) -> float:
        """``1 - 1/mu`` (in (0, 1))."""
        return 1.0 - 1.0 / self.mu

    @property
    def alpha(self) -> float:
        """Gain ``alpha`` (1/s) by :attr:`alpha_rule`, divided by :attr:`time_margin`."""
        if self.alpha_rule == "matlab":
            base = alpha_matlab(self.mu, self.k, self.period_s)
        else:
            base = alpha_paper(self.mu, self.k, self.r, self.period_s)
        return base / self.time_margin

    @property
    def v_max(self) -> float:
        """``V = -h`` on the edge of ``D_i``: ``(d^2 - c^2)/2``."""
        return 0.5 * (self.d * self.d - self.c * self.c)

    @property
    def r_bar(self) -> float:
        """Assumption 3's bound, :func:`r_bar` of these parameters."""
        return r_bar(self.mu, self.k, self.c, self.d)

    @property
    def time_bound_s(self) -> float:
        """:func:`fxt_time_bound` at :attr:`alpha` (s)."""
        return fxt_time_bound(self.mu, self.k, self.r, self.alpha)
