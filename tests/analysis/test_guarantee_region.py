"""Where the guarantee can hold: the identity behind "not a priori", the necessary conditions on
constructed starts, and the necessary conditions against the classes of a closed-loop run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fxts_analysis import guarantee_region as gr
from fxts_analysis.guarantee import settling_time_bound
from fxts_controller.controller import ControllerSettings, LowLevelController, segway_lie

C = 0.005


@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0, 1.0), (10.0, 1.0, 10.0, 1.0)])
@pytest.mark.parametrize("e", [(0.05, 0.0, 0.0, 0.0), (-0.2, 0.0, 0.1, 0.0), (0.0, 0.0, -0.3, 0.0)])
def test_at_rest_an_error_in_the_p_theta_plane_is_out_of_reach_of_every_input(weights, e) -> None:
    z = (0.7, 0.0, -0.05, 0.0)  # any target at rest
    x = tuple(zi + ei for zi, ei in zip(z, e))
    h, lfh, lgh = segway_lie(*x, *z, 0.0, 0.0, 0.0, 0.0, 0.5 * C * C, *weights)
    assert h < 0 and lfh == 0.0 and lgh == 0.0
    # The QP can only answer with the slack: exactly the rho of null_plane_rho, above r_bar near C_i.
    s = ControllerSettings(barrier_weights=weights)
    res = LowLevelController(s).step(x, z, 0.0)
    assert res.u_l == 0.0
    assert res.slack / (2 * s.fxt.alpha) == pytest.approx(gr.null_plane_rho(-h, s.fxt.mu), rel=1e-12)
    assert gr.null_plane_rho(1e-8, 2.0) > 1e3 > s.r_bar


def test_the_envelope_falls_to_zero_at_the_settling_time() -> None:
    alpha, mu, rho, v0 = 4.93, 2.0, 0.8, 0.05
    tau = settling_time_bound(v0, rho, alpha, mu)
    t = np.linspace(0.0, 2 * tau, 400)
    phi = gr.envelope(v0, rho, alpha, mu, t)
    assert phi[0] == pytest.approx(v0) and np.all(np.diff(phi) <= 1e-15)
    assert np.all(phi[t > tau * 1.001] == 0.0) and np.all(phi[t < tau * 0.99] > 0.0)


def test_a_start_inside_c_admits_the_premises_and_a_position_error_at_rest_does_not() -> None:
    check = gr.PeriodCheck(0.2, (1.0, 1.0, 1.0, 1.0), C, 25.0)
    z = np.zeros(4)
    inside = np.array([0.0, 0.0, 0.0, 0.5 * C])
    assert gr.check_period(check, inside, z, alpha=4.93, mu=2.0, r_bar=1.03)["ok"]
    along_p = np.array([1.05 * C, 0.0, 0.0, 0.0])  # reachable by T with some input (0.93 c) ...
    assert 1.0 + check.margin(along_p, z, None) < 1.0
    for alpha in (0.3, 1.0, 4.93, 36.3, 200.0):  # ... but never under the fixed-time envelope
        out = gr.check_period(check, along_p, z, alpha=alpha, mu=2.0, r_bar=1.03)
        assert not out["ok"], out
    # The settling premise's lower bound on alpha: (mu/T) atan(V0^(1/mu)).
    v0 = 0.5 * ((1.05 * C) ** 2 - C * C)
    low = 2.0 / 0.2 * math.atan(math.sqrt(v0))
    assert gr.check_period(check, along_p, z, alpha=0.99 * low, mu=2.0, r_bar=1.03)["why"].startswith("settling")


def test_every_period_a_run_classes_guaranteed_passes_the_necessary_conditions() -> None:
    from fxts_analysis.closed_loop import run_closed_loop
    from fxts_analysis.period_stats import from_loop

    cfg = gr.Config("near", "paper1", controller={"barrier_weights": (1.0,) * 4, "slack_bound": "assumption3",
                                                   "w_delta": 1.0})
    settings, starts = gr.period_starts(cfg)
    stats = from_loop(run_closed_loop(settings))
    ctl = settings.controller
    check = gr.PeriodCheck(ctl.fxt.period_s, tuple(ctl.barrier_weights), ctl.fxt.c, settings.plant.u_max)
    guaranteed = [r.i for r in stats.records if r.guarantee == "guaranteed"]
    assert guaranteed == [24, 25]
    for i, e0, z in starts:
        if i in guaranteed:
            assert gr.check_period(check, e0, z, alpha=ctl.fxt.alpha, mu=ctl.fxt.mu, r_bar=ctl.r_bar)["ok"], i
