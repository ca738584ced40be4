"""The fixed-time property itself, on a system where the paper's assumptions hold on all of D.

The Segway has L_g h = 0 directions (g has no p, theta entries), so there the assumptions fail in
most of D_i (tests/fxts_controller/test_controller.py shows it). On an unstable scalar plant
``x' = 2x + u`` every error is actuated, so with the paper's alpha rule, enough input and a slack
too expensive to use, the QP's condition holds without relaxation (rho = delta/2alpha < r), and
the theorem says: from every x in D = {|x - z| <= d}, h >= 0 by t = T. The exponential baseline,
which only asks V' <= -lambda V, never gets there in finite time.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from fxts_controller.controller import ControllerSettings, LowLevelController
from fxts_controller.fxt_params import FxtParams
from fxts_controller.status import SOLVED

T, C, D, DT = 0.2, 0.05, 0.6, 1e-4


class UnstableScalar:
    """``x' = 2 x + u``: one state, one input, unstable."""

    n_states = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.array([2.0 * x[0]])

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.array([1.0])

    def linearization(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) = (2, 1): the model is linear; the moving reference follows it."""
        return np.array([[2.0]]), np.array([1.0])


def _settings(mode: str, **extra: object) -> ControllerSettings:
    return ControllerSettings(
        **extra,  # type: ignore[arg-type]
        mode=mode,
        u_max=100.0,
        fxt=FxtParams(period_s=T, c=C, d=D, alpha_rule="paper"),
        w_delta=1e6,  # slack too expensive to use: delta* ~ 0, so rho < r
        c_delta=0.0,
        barrier_weights=(1.0,),
    )


def _run(mode: str, x0: float, z: float, **extra: object) -> tuple[float | None, float, float, float]:
    """(first time h >= 0 or None, max rho = delta/(2 alpha), h at T, min h from the first
    time h >= 0 to T inclusive, nan if never reached).

    With ``reference="moving"`` the barrier's reference starts at ``z`` and moves as
    ``z(t) = z e^{2t}`` (the model with ``u_m = 0``); ``h`` is measured against it here too.
    """
    s = _settings(mode, **extra)
    ctl = LowLevelController(s, model=UnstableScalar())
    moving = s.reference == "moving"
    x, reached, rho = x0, None, 0.0
    h_after = math.inf
    for k in range(round(T / DT)):
        t = k * DT
        zt = z * math.exp(2.0 * t) if moving else z
        res = ctl.step((x,), (z,), 0.0, (z,), t) if moving else ctl.step((x,), (z,), 0.0)
        assert res.status == SOLVED and abs(res.u) <= s.u_max
        assert res.h == pytest.approx(0.5 * C * C - 0.5 * (x - zt) ** 2, rel=1e-9, abs=1e-15)
        if res.h >= 0.0 and reached is None:
            reached = t
        if reached is not None:
            h_after = min(h_after, 0.5 * C * C - 0.5 * (x - zt) ** 2)
        rho = max(rho, res.slack / (2.0 * s.fxt.alpha))
        # RK4 of x' = 2x + u with u held over the step.
        u = res.u
        k1 = 2 * x + u
        k2 = 2 * (x + 0.5 * DT * k1) + u
        k3 = 2 * (x + 0.5 * DT * k2) + u
        k4 = 2 * (x + DT * k3) + u
        x += DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    z_end = z * math.exp(2.0 * T) if moving else z
    h_end = 0.5 * C * C - 0.5 * (x - z_end) ** 2
    h_after = min(h_after, h_end) if reached is not None else math.nan
    return reached, rho, h_end, h_after


STARTS = [(z + e, z) for z, e in zip(
    [random.Random(i).uniform(-1, 1) for i in range(12)],
    [random.Random(100 + i).choice([-1, 1]) * random.Random(200 + i).uniform(1.5 * C, D) for i in range(12)],
)] + [(D, 0.0), (-D, 0.0)]


VARIANTS = {
    "paper": {},
    "slack_floor_10": {"slack_floor": 10.0},
    "moving_reference": {"reference": "moving", "slack_floor": 10.0},
}


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize(("x0", "z"), STARTS)
def test_fixed_time_reaches_c_within_t_from_all_of_d(x0: float, z: float, variant: str) -> None:
    """The theorem, with the paper's barrier and with the robust profile's deviations: the slack
    floor changes nothing where the slack is too expensive to use (the theorem's setting), and on
    the moving reference z(t) the same condition holds for the time-varying barrier (every error
    is actuated, so the assumptions hold on all of D again)."""
    s = _settings("fxt", **VARIANTS[variant])
    reached, rho, h_end, h_after = _run("fxt", x0, z, **VARIANTS[variant])
    assert rho < s.fxt.r, "the assumption (rho < r) must hold for the theorem to apply"
    assert reached is not None and reached <= s.fxt.time_bound_s <= T
    # ... and it stays in C at every step from then to the end of the period, x(T) included.
    assert h_after >= 0.0
    assert h_end >= 0.0


@pytest.mark.parametrize(("x0", "z"), STARTS[-2:])
def test_exponential_baseline_does_not_reach_c_in_finite_time(x0: float, z: float) -> None:
    reached, _, h_end, _ = _run("exponential", x0, z)
    assert reached is None and h_end < 0.0
    assert math.isfinite(h_end)
