"""PlantSettings.validate: every bad value is refused with a message naming its parameter."""

from __future__ import annotations

import math

import pytest

from segway_sim.settings import PlantSettings

BAD = [
    ("dt", {"dt": 0.0}),
    ("dt", {"dt": -1e-4}),
    ("dt", {"dt": math.nan}),
    ("dt", {"dt": math.inf}),
    ("dt", {"dt": 1.5e-10}),  # rounds to 0 ns
    ("dt", {"dt": 1.00000005e-4}),  # 100000.05 ns
    ("dt", {"dt": 2.5e-9}),
    ("u_max", {"u_max": 0.0}),
    ("u_max", {"u_max": -25.0}),
    ("u_max", {"u_max": math.nan}),
    ("u_max", {"u_max": math.inf}),
    ("x0", {"x0": (0.0, 0.0, 0.0)}),
    ("x0", {"x0": (0.0, 0.0, 0.0, 0.0, 0.0)}),
    ("x0", {"x0": ()}),
    ("x0", {"x0": (0.0, math.nan, 0.0, 0.0)}),
    ("x0", {"x0": (0.0, 0.0, math.inf, 0.0)}),
    ("mode", {"mode": "fast"}),
    ("mode", {"mode": "Lockstep"}),
    ("mode", {"mode": ""}),
    ("duration_s", {"duration_s": -1.0}),
    ("duration_s", {"duration_s": math.nan}),
    ("duration_s", {"duration_s": math.inf}),
    ("duration_s", {"duration_s": 0.00015}),  # 1.5 steps of 1e-4
    ("duration_s", {"dt": 1e-3, "duration_s": 1.0005}),
    ("command_timeout_s", {"command_timeout_s": -1.0}),
    ("command_timeout_s", {"command_timeout_s": 0.0}),
    ("command_timeout_s", {"command_timeout_s": math.nan}),
    ("start_timeout_s", {"start_timeout_s": -0.5}),
    ("start_timeout_s", {"start_timeout_s": math.inf}),
    ("expected_subscribers", {"expected_subscribers": -1}),
    ("expected_readers", {"expected_readers": ("fxts_planner", "")}),
    ("expected_readers", {"expected_readers": ("/",)}),
]


@pytest.mark.parametrize(("name", "kwargs"), BAD, ids=[f"{n}={v}" for n, kw in BAD for v in [list(kw.values())[-1]]])
def test_bad_value_raises_value_error_naming_the_parameter(name: str, kwargs: dict) -> None:
    with pytest.raises(ValueError, match=rf"segway_sim\.{name}\b"):
        PlantSettings(**kwargs).validate()


GOOD = [
    {},
    {"dt": 1e-3, "duration_s": 1.0},
    {"dt": 1e-4, "duration_s": 0.05},
    {"dt": 1e-9, "duration_s": 1e-6},
    {"dt": 3e-4, "duration_s": 0.9},  # 3000.000...04 steps: a multiple within float round-off
    {"mode": "realtime", "u_max": 0.5, "x0": (0.0, 0.0, 0.0, 0.0)},
    {"command_timeout_s": 0.01, "start_timeout_s": 1e3, "expected_subscribers": 3},
    {"expected_readers": ("fxts_planner", "/ns/fxts_controller")},
]


@pytest.mark.parametrize("kwargs", GOOD)
def test_good_values_validate_and_return_self(kwargs: dict) -> None:
    settings = PlantSettings(**kwargs)
    assert settings.validate() is settings


@pytest.mark.parametrize(
    ("dt", "duration_s", "dt_ns", "steps"),
    [(1e-4, 0.05, 100_000, 500), (1e-3, 1.0, 1_000_000, 1000), (1e-4, 0.0, 100_000, 0), (3e-4, 0.9, 300_000, 3000)],
)
def test_dt_ns_and_steps(dt: float, duration_s: float, dt_ns: int, steps: int) -> None:
    s = PlantSettings(dt=dt, duration_s=duration_s).validate()
    assert (s.dt_ns, s.steps) == (dt_ns, steps)


def test_from_mapping_converts_ros_values_and_ignores_unknown_keys() -> None:
    s = PlantSettings.from_mapping({"x0": [1, 2, 3, 4], "dt": 1e-3, "mode": "realtime", "unrelated": 1})
    assert s.x0 == (1.0, 2.0, 3.0, 4.0)
    assert all(isinstance(v, float) for v in s.x0)
    assert (s.dt, s.mode, s.u_max) == (1e-3, "realtime", PlantSettings.u_max)


def test_from_mapping_validates() -> None:
    with pytest.raises(ValueError, match=r"segway_sim\.x0"):
        PlantSettings.from_mapping({"x0": [0.0, 0.0]})
