"""Regression of the paper's two experiments on the nonlinear Segway (single process, dt = 1e-4 s).

The numbers asserted are the ones measured with the controller defaults (docs/reproduction.md);
they document what is and is not reproduced. Scenario numbers come from config/paper{1,2}.yaml.
"""

from __future__ import annotations

import numpy as np
import pytest
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.safety import distance_to_box
from fxts_analysis.sweep import judge, loop_settings

# The paper's own tuning, as the controller shipped before the reproduction's choices (the negative baseline).
PAPER_TUNING = {"alpha_rule": "paper", "c_delta": 10.0, "w_delta": 1.0, "barrier_weights": (1.0, 1.0, 1.0, 1.0)}


@pytest.fixture(scope="module")
def scenario1():
    r = run_closed_loop(loop_settings("paper1", duration_s=5.0))
    return r, judge(r)


def test_scenario1_bounds_feasibility_and_excursion(scenario1) -> None:
    """Met: |u| <= 25, x(t) in X, the MPC feasible at all 26 plans, X_T left inside a period and
    every x(iT) back in X_T (Fig. 3 middle)."""
    r, v = scenario1
    assert v.max_abs_u <= 25.0
    assert not v.left_safe_set
    assert v.first_mpc_infeasible_period is None and len(r.plans) == 26
    assert v.left_target_set
    assert all(p.x_in_XT for p in v.periods)
    # Period i covers [(i-1)T, iT): row k of the trajectory lies in period k // n + 1.
    n = r.settings.steps_per_period
    outside = np.nonzero(distance_to_box(r.x, np.asarray(r.settings.planner.x_t_bounds)) > 0.0)[0]
    assert sorted({int(k) // n + 1 for k in outside}) == [3, 5, 10]


def test_scenario1_ratio_measured(scenario1) -> None:
    """Not met: ||x(iT) - z_i|| <= c. Measured max ratio 1.443 (period 14); median 1.15."""
    _, v = scenario1
    ratios = np.array([p.dist_to_target for p in v.periods]) / 0.005
    assert len(ratios) == 25
    assert v.max_dist_ratio == pytest.approx(1.443, abs=5e-4)
    assert int(np.argmax(ratios)) + 1 == 14
    assert float(np.median(ratios)) == pytest.approx(1.15, abs=5e-3)
    assert not v.periodic_safety


def test_scenario1_paper_tuning_is_worse() -> None:
    """The paper's alpha rule (36.3 /s) with an expensive slack: ratio ~9, MPC infeasible at T."""
    v = judge(run_closed_loop(loop_settings("paper1", duration_s=1.0, controller=PAPER_TUNING)))
    assert v.first_mpc_infeasible_period == 1
    assert v.max_dist_ratio > 5.0


def _scenario2(mode: str):
    r = run_closed_loop(loop_settings("paper2", mode=mode, duration_s=0.25))
    return r, judge(r)


def test_scenario2_fixed_time_beats_exponential() -> None:
    """Met: FxT in X_T at 1T with the MPC feasible at 1T; the exponential baseline (matched rate
    lambda = 10.57 /s, computed with the weighted barrier's V on the edge of D_i) is outside X_T at 1T (theta = 0.5012 > 0.5; FxT 0.4993: a 2 mrad margin) and the MPC is infeasible at 1T."""
    r_f, v_f = _scenario2("fxt")
    r_e, v_e = _scenario2("exponential")
    assert r_e.settings.controller.exp_rate == pytest.approx(10.57, abs=0.01)
    assert v_f.periods[0].x_in_XT and v_f.first_mpc_infeasible_period is None
    assert not v_e.periods[0].x_in_XT and v_e.first_mpc_infeasible_period == 1
    assert v_f.max_abs_u <= 25.0 and v_e.max_abs_u <= 25.0
    # Both miss c at 1T (FxT 1.25 c, exponential 1.69 c); FxT is the closer.
    assert 1.0 < v_f.max_dist_ratio < 1.3 < 1.6 < v_e.max_dist_ratio < 1.8


# --- DEVIATION from the paper (docs/reproduction.md section 3b): the planner's reset_weight -------

RESET_WEIGHT = 2.2e4  # the smallest tested weight with max ratio <= 1 over scenario 1's 25 periods


def test_deviation_reset_weight_meets_the_ratio_in_scenario1_for_5s() -> None:
    """DEVIATION: with w ||z_0 - x||^2 (w = 2.2e4) in the MPC cost, scenario 1 is periodically
    safe over the paper's 5 s (max ratio 0.969, MPC feasible at all 26 plans). Fragile: 2.0e4
    gives 1.017, 2.1e4 1.463; and the run enters a 1.84 c limit cycle after ~5.4 s (not asserted)."""
    r = run_closed_loop(loop_settings("paper1", duration_s=5.0, planner={"reset_weight": RESET_WEIGHT}))
    v = judge(r)
    assert v.first_mpc_infeasible_period is None and len(r.plans) == 26
    assert v.max_dist_ratio <= 1.0
    assert v.periodic_safety


def test_deviation_reset_weight_loses_scenario2_distinction() -> None:
    """DEVIATION, same absolute weight in scenario 2: FxT ends the first period outside X_T
    (theta(T) = 0.5011) with the MPC infeasible at 1T, like the exponential baseline."""
    r = run_closed_loop(loop_settings("paper2", mode="fxt", duration_s=0.25, planner={"reset_weight": RESET_WEIGHT}))
    v = judge(r)
    assert not v.periods[0].x_in_XT and v.first_mpc_infeasible_period == 1
