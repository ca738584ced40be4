"""The planner node's parameter table reaches every MpcSettings option it should (no graph)."""

from __future__ import annotations

import math

import pytest
from fxts_analysis import scenarios
from fxts_planner.errors import ConfigError
from fxts_planner.mpc import MpcSettings
from fxts_planner.node import PARAMS, settings_from


def _defaults() -> dict[str, object]:
    return {p.name: p.default for p in PARAMS}


def test_defaults_are_the_paper_problem() -> None:
    assert settings_from(_defaults()) == MpcSettings()


def test_defaults_are_the_papers_numbers() -> None:
    """Scenario 1 and the MATLAB reference's tuning, written out: Q, R, Q_f, N, |u_m| <= 15 V."""
    s = MpcSettings()
    assert s.q_diag == (10.0, 1e-3, 1e-5, 1e-5)
    assert s.r == 1e-3
    assert s.qf_diag == (1000.0, 1000.0, 1000.0, 2000.0)
    assert s.horizon == 25
    assert s.um_max == 15.0
    assert (s.period_s, s.c, s.d) == (0.2, 0.005, 0.6)
    assert s.x_t_bounds == (10.0, 5.0, 0.3, 10.0 * math.pi)
    assert s.terminal == "origin"  # X_F = {0}


@pytest.mark.parametrize(("name", "period_s", "c", "d", "theta_max"), [
    ("paper1", 0.2, 0.005, 0.6, 0.3),
    ("paper2", 0.25, 0.04, 1.0, 0.5),
])
def test_scenarios_give_the_planner_the_papers_numbers(name: str, period_s: float, c: float, d: float,
                                                        theta_max: float) -> None:
    sc = scenarios.load(name)
    values = {**_defaults(), **sc.params["fxts_planner"]}
    s = settings_from(values)
    assert (s.period_s, s.c, s.d, s.horizon, s.um_max, s.r) == (period_s, c, d, 25, 15.0, 1e-3)
    assert s.x_t_bounds == (10.0, 5.0, theta_max, 10.0 * math.pi)
    assert s.q_diag == (10.0, 1e-3, 1e-5, 1e-5) and s.qf_diag == (1000.0, 1000.0, 1000.0, 2000.0)
    assert sc.params["fxts_controller"]["u_max"] == sc.params["segway_sim"]["u_max"] == 25.0


def test_reset_weight_param_reaches_the_settings() -> None:
    values = {**_defaults(), "reset_weight": 3e4}
    assert settings_from(values).reset_weight == 3e4


def test_negative_reset_weight_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="reset_weight"):
        settings_from({**_defaults(), "reset_weight": -1.0})


def test_reset_radius_param_zero_means_c_and_reaches_the_settings() -> None:
    assert _defaults()["reset_radius"] == 0.0
    assert settings_from(_defaults()).reset_radius is None
    assert settings_from({**_defaults(), "reset_radius": 0.003}).reset_tol == 0.003


@pytest.mark.parametrize("radius", [-1.0, 0.006])
def test_reset_radius_outside_0_c_is_a_config_error(radius: float) -> None:
    with pytest.raises(ConfigError, match="reset_radius"):
        settings_from({**_defaults(), "reset_radius": radius})
