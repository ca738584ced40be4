"""Table-driven tests of the fixed-time parameters and the barrier helpers."""

from __future__ import annotations

import math

import numpy as np

import pytest

from fxts_controller.barrier import barrier, lie_derivatives
from fxts_controller.errors import ConfigError
from fxts_controller.fxt_params import (
    FxtParams,
    alpha_matlab,
    alpha_paper,
    fxt_domain,
    fxt_time_bound,
    r_bar,
)


@pytest.mark.parametrize(
    ("mu", "k", "r", "T", "expected"),
    [
        (2.0, 0.33, 0.5, 0.2, 2.0 * math.pi / (0.2 * math.sqrt(0.75))),  # pi branch: 36.276
        (2.0, 0.99, 0.1, 0.2, 2.0 * 0.99 / (0.01 * 0.2)),  # k -> 1: the k branch wins (990)
        (3.0, 0.5, 0.9, 0.25, 3.0 * math.pi / (0.25 * math.sqrt(1 - 0.81))),
    ],
)
def test_alpha_paper(mu, k, r, T, expected) -> None:
    assert alpha_paper(mu, k, r, T) == pytest.approx(expected)
    assert fxt_time_bound(mu, k, r, alpha_paper(mu, k, r, T)) <= T * (1 + 1e-12)


def test_alpha_matlab_and_its_time_bound() -> None:
    a = alpha_matlab(2.0, 0.33, 0.2)
    assert a == pytest.approx(2.0 * 0.33 / (0.67 * 0.2))  # 4.925 1/s
    # Only the rho >= r branch meets T with this gain; the pi branch needs about 1.47 s.
    assert 2.0 * 0.33 / (a * 0.67) == pytest.approx(0.2)
    assert fxt_time_bound(2.0, 0.33, 0.5, a) == pytest.approx(2.0 * math.pi / (a * math.sqrt(0.75)))
    assert fxt_time_bound(2.0, 0.33, 0.5, a) > 1.4


@pytest.mark.parametrize(("margin", "rule"), [(1.0, "paper"), (0.5, "paper"), (0.8, "matlab")])
def test_alpha_property_and_time_margin(margin, rule) -> None:
    p = FxtParams(time_margin=margin, alpha_rule=rule).validate()
    base = alpha_paper(2.0, 0.33, 0.5, 0.2) if rule == "paper" else alpha_matlab(2.0, 0.33, 0.2)
    assert p.alpha == pytest.approx(base / margin)
    if rule == "paper":
        assert p.time_bound_s <= margin * p.period_s * (1 + 1e-12)
    assert p.gamma1 == 1.5 and p.gamma2 == 0.5


@pytest.mark.parametrize(
    ("mu", "k", "c", "d"), [(2.0, 0.33, 0.005, 0.6), (2.0, 0.33, 0.04, 1.0), (3.0, 0.9, 0.01, 0.5)]
)
def test_r_bar(mu, k, c, d) -> None:
    s = ((d * d - c * c) / 2.0) ** (1.0 / mu)
    assert r_bar(mu, k, c, d) == pytest.approx(s / (2 * k) + k / (2 * s))
    assert r_bar(mu, k, c, d) >= 1.0  # AM-GM: Assumption 3 always allows rho >= 1


def test_domain_whole_space_below_one_and_branches() -> None:
    a = alpha_paper(2.0, 0.33, 0.5, 0.2)
    dom = fxt_domain(mu=2.0, k=0.33, r=0.5, alpha=a, delta=0.0)
    assert dom.h_min == -math.inf and dom.settling_time_s == pytest.approx(2 * math.pi / (a * math.sqrt(0.75)))
    dom = fxt_domain(mu=2.0, k=0.33, r=0.5, alpha=a, delta=1.5 * a)  # rho = 0.75 in [r, 1)
    assert dom.h_min == -math.inf and dom.settling_time_s == pytest.approx(2 * 0.33 / (a * 0.67))
    dom = fxt_domain(mu=2.0, k=0.33, r=0.5, alpha=a, delta=4.0 * a)  # rho = 2
    assert dom.h_min == pytest.approx(-(0.33**2) * (2.0 - math.sqrt(3.0)) ** 2)


@pytest.mark.parametrize(("k", "c", "d", "covers"), [(0.33, 0.005, 0.6, False), (0.9, 0.005, 0.6, True)])
def test_assumption3_covers_d_only_when_s_le_k(k, c, d, covers) -> None:
    """At rho = r_bar the domain edge is at V = (k t)^mu with t = rho - sqrt(rho^2-1).

    It reaches V_max = s^mu (the edge of D_i) iff s <= k. The paper's scenario-1 numbers have
    s = 0.424 > k = 0.33: Assumption 3 then admits slacks whose domain misses part of D_i.
    """
    p = FxtParams(k=k, c=c, d=d).validate()
    dom = fxt_domain(mu=p.mu, k=k, r=p.r, alpha=p.alpha, delta=2 * p.alpha * p.r_bar)
    assert (dom.h_min <= -p.v_max * (1 - 1e-9)) is covers


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("mu", 0.8, "fxt.mu must be > 1 (got 0.8)"),
        ("mu", math.nan, "fxt.mu must be > 1"),
        ("k", 1.0, "fxt.k must be in (0, 1)"),
        ("r", 0.0, "fxt.r must be in (0, 1)"),
        ("period_s", -0.2, "fxt.period_s must be finite and > 0"),
        ("c", 0.0, "fxt.c must be finite and > 0"),
        ("d", 0.004, "fxt.d must be finite and > fxt.c"),
        ("time_margin", 1.5, "fxt.time_margin must be in (0, 1]"),
        ("time_margin", 0.0, "fxt.time_margin must be in (0, 1]"),
        ("alpha_rule", "fast", "fxt.alpha_rule must be one of"),
    ],
)
def test_validate_errors(field, value, needle) -> None:
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        FxtParams(**{field: value}).validate()


def test_defaults_are_valid_and_frozen() -> None:
    p = FxtParams().validate()
    with pytest.raises(AttributeError):
        p.mu = 3.0  # type: ignore[misc]


@pytest.mark.parametrize("n", [4, 3])
def test_barrier_and_lie_derivatives(n) -> None:
    x = [0.1, -0.2, 0.3, 0.05][:n]
    z = [0.0, 0.1, 0.2, 0.0][:n]
    f = [1.0, 2.0, -1.0, 0.5][:n]
    g = [0.0, 0.5, 0.0, -2.0][:n]
    e = [a - b for a, b in zip(x, z, strict=True)]
    assert barrier(x, z, 0.005) == pytest.approx(0.5 * 0.005**2 - 0.5 * sum(v * v for v in e))
    lf, lg = lie_derivatives(x, z, f, g)
    assert lf == pytest.approx(-sum(a * b for a, b in zip(e, f, strict=True)))
    assert lg == pytest.approx(-sum(a * b for a, b in zip(e, g, strict=True)))


def test_weighted_barrier_and_lie_derivatives() -> None:
    """h = c^2/2 - e'We/2 and its Lie derivatives; W >= I puts {h >= 0} inside the c-ball."""
    x = [0.1, -0.2, 0.3, 0.05]
    z = [0.0, 0.1, 0.2, 0.0]
    f = [1.0, 2.0, -1.0, 0.5]
    g = [0.0, 0.5, 0.0, -2.0]
    w = [10.0, 1.0, 10.0, 2.0]
    e = [a - b for a, b in zip(x, z, strict=True)]
    assert barrier(x, z, 0.005, w) == pytest.approx(0.5 * 0.005**2 - 0.5 * sum(wi * v * v for wi, v in zip(w, e, strict=True)))
    lf, lg = lie_derivatives(x, z, f, g, w)
    assert lf == pytest.approx(-sum(wi * a * b for wi, a, b in zip(w, e, f, strict=True)))
    assert lg == pytest.approx(-sum(wi * a * b for wi, a, b in zip(w, e, g, strict=True)))
    assert barrier(x, z, 0.005, [1.0] * 4) == pytest.approx(barrier(x, z, 0.005))
    rng = np.random.default_rng(0)
    for _ in range(200):
        ev = rng.normal(size=4) * 0.004
        if barrier(list(ev), [0.0] * 4, 0.005, w) >= 0.0:
            assert np.linalg.norm(ev) <= 0.005
