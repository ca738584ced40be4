"""The robust profile (config/robust1.yaml, robust2.yaml): the paper's scenarios under three labelled
DEVIATIONS, one configuration for both (docs/reproduction.md section 6).

* ``fxts_controller.reference = moving``: the barrier on the plan's reference ``z(t)``;
* ``fxts_controller.slack_floor = 10``: the slack enters as ``delta max(|h|, 10 c^2/2)``;
* ``fxts_planner.reset_weight_c2 = 10``: the MPC pays ``(10/c^2) ||z_0 - x||^2``.

Closed loop on the nonlinear Segway, single process (dt = 1e-4 s, the controller every step).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from fxts_analysis import scenarios
from fxts_analysis.chattering import chattering
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import judge, loop_settings

CONFIG = Path(scenarios.__file__).resolve().parent.parent / "config"
DEVIATIONS = {"fxts_controller": {"reference": "moving", "slack_floor": 10.0}, "fxts_planner": {"reset_weight_c2": 10.0}}


@pytest.fixture(scope="module")
def robust1_10s():
    r = run_closed_loop(loop_settings("robust1", duration_s=10.0))
    return r, judge(r)


def test_robust_profiles_are_one_configuration_on_the_paper_scenarios() -> None:
    """Both files name the same deviations and nothing else; every other value is the paper's."""
    for name, base in (("robust1", "paper1"), ("robust2", "paper2")):
        doc = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())
        assert doc.pop("fxts_launch")["base"] == base
        assert {n: b["ros__parameters"] for n, b in doc.items()} == DEVIATIONS
        robust, paper = scenarios.load(name), scenarios.load(base)
        for node in scenarios.NODES:
            extra = DEVIATIONS.get(node, {})
            assert robust.params[node] == {**paper.params[node], **extra}


def test_robust1_meets_the_ratio_over_25_and_50_periods(robust1_10s) -> None:
    """Scenario 1 for 10 s: max ||x(iT) - z_i|| / c = 0.660 (period 4), <= 1 in every period,
    the MPC feasible at all 51 plans, |u| <= 25 (max 6.85 V). The barrier is never violated
    (h >= 0.56 c^2/2 at every step) and the low level acts only inside C_i (|u_l| <= 0.013 V)."""
    r, v = robust1_10s
    ratios = np.array([p.dist_to_target for p in v.periods]) / r.settings.planner.c
    assert len(ratios) == 50 and len(r.plans) == 51
    assert float(np.max(ratios[:25])) <= 1.0 and float(np.max(ratios)) <= 1.0
    assert v.max_dist_ratio == pytest.approx(0.660, abs=1e-3)
    assert v.first_mpc_infeasible_period is None
    assert v.max_abs_u <= 25.0
    assert v.periodic_safety
    assert float(np.min(r.h)) >= 0.0
    assert float(np.max(np.abs(r.u_l))) < 0.02


def test_each_deviation_is_needed_in_scenario1() -> None:
    """Without the moving reference (the paper's target barrier) the 10 s run reaches 1.85 c; without
    the reset weight (the paper's reset placement) 1.19 c."""
    target = judge(run_closed_loop(loop_settings("robust1", duration_s=10.0, controller={"reference": "target"})))
    assert target.max_dist_ratio > 1.5
    free_reset = judge(run_closed_loop(loop_settings("robust1", duration_s=10.0, planner={"reset_weight_c2": 0.0})))
    assert free_reset.max_dist_ratio > 1.1


def test_slack_floor_removes_the_chattering_where_it_appeared() -> None:
    """Chattering measure (fxts_analysis.chattering) over 10 s on the run where the reproduction saw
    it (paper1 with the planner's reset_weight = 2.2e4, the paper's target barrier): with the
    paper's slack the worst period has 889 sign changes of u_l and a total variation of u of
    18,064 V, and the run ends in a 1.84 c cycle at |u| = 25 V; with slack_floor = 10, at most 1
    sign change and 8.4 V per period, max ratio 0.969 over all 50 periods."""
    n = round(0.2 / 1e-4)
    kw = {"duration_s": 10.0, "planner": {"reset_weight": 2.2e4}}
    before_run = run_closed_loop(loop_settings("paper1", **kw))
    before = chattering(u_l=before_run.u_l, u=before_run.u, steps_per_period=n)
    assert before.max_sign_changes > 500 and before.max_total_variation > 10_000.0
    assert judge(before_run).max_dist_ratio > 1.5
    after_run = run_closed_loop(loop_settings("paper1", controller={"slack_floor": 10.0}, **kw))
    after = chattering(u_l=after_run.u_l, u=after_run.u, steps_per_period=n)
    assert after.max_sign_changes <= 2 and after.max_total_variation < 10.0
    assert judge(after_run).max_dist_ratio <= 1.0


def test_robust2_keeps_the_paper_contrast() -> None:
    """Scenario 2 under the same profile: FxT is back in X_T at 1T (theta 0.4981) with the MPC
    feasible there; the exponential baseline is not (theta 0.5008) and the MPC is infeasible at 1T."""
    v = {m: judge(run_closed_loop(loop_settings("robust2", mode=m, duration_s=0.25))) for m in ("fxt", "exponential")}
    assert v["fxt"].periods[0].x_in_XT and v["fxt"].first_mpc_infeasible_period is None
    assert not v["exponential"].periods[0].x_in_XT and v["exponential"].first_mpc_infeasible_period == 1
    assert v["fxt"].max_abs_u <= 25.0 and v["exponential"].max_abs_u <= 25.0


def test_a_base_must_be_a_built_in_scenario_without_a_base(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("fxts_launch: {base: paper3}\n")
    with pytest.raises(scenarios.ScenarioError, match="base .* must name a built-in scenario"):
        scenarios.load(str(bad))
    chained = tmp_path / "chained.yaml"
    chained.write_text("fxts_launch: {base: robust1}\n")
    with pytest.raises(scenarios.ScenarioError, match="has a base of its own"):
        scenarios.load(str(chained))
    own = tmp_path / "own.yaml"
    own.write_text("fxts_launch: {base: paper2, duration_s: 0.5}\nfxts_controller: {ros__parameters: {mode: exponential}}\n")
    s = scenarios.load(str(own))
    assert s.duration_s == 0.5 and s.value("fxts_controller", "mode") == "exponential"
    assert s.value("segway_sim", "x0") == scenarios.load("paper2").value("segway_sim", "x0")


@pytest.mark.parametrize(("node", "param", "value"), [
    ("fxts_controller", "slack_floor", -1.0),
    ("fxts_controller", "reference", "ahead"),
    ("fxts_planner", "reset_weight_c2", -0.1),
])
def test_the_deviation_parameters_are_validated(node: str, param: str, value: object) -> None:
    with pytest.raises(scenarios.ScenarioError, match=param):
        scenarios.load("robust1", overrides=[f"{node}.{param}={value}"])
