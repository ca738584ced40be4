"""The planner node's parameter table reaches every MpcSettings option it should (no graph)."""

from __future__ import annotations

import pytest
from fxts_planner.errors import ConfigError
from fxts_planner.mpc import MpcSettings
from fxts_planner.node import PARAMS, settings_from


def _defaults() -> dict[str, object]:
    return {p.name: p.default for p in PARAMS}


def test_defaults_are_the_paper_problem() -> None:
    assert settings_from(_defaults()) == MpcSettings()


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
