"""A scenario asks for the sensor and the estimator with one key; the paper's scenarios keep their graph."""

from __future__ import annotations

from pathlib import Path

import pytest
from fxts_analysis import scenarios
from fxts_ros.graph import GRAPH, with_estimator


def _write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("name", ["paper1", "paper2", "robust1", "robust2"])
def test_the_papers_scenarios_keep_the_papers_graph(name: str) -> None:
    s = scenarios.load(name)
    assert s.graph is GRAPH
    assert set(s.params) == {"segway_sim", "fxts_planner", "fxts_controller"}


def test_estimator_true_adds_the_sensor_and_the_estimator_and_remaps_the_readers(tmp_path: Path) -> None:
    s = scenarios.load(_write(tmp_path, "fxts_launch: {base: paper2, estimator: true}\n"))
    assert s.graph == with_estimator(GRAPH)
    assert s.graph.names == ("fxts_recorder", "segway_sim", "segway_sensor", "fxts_estimator", "fxts_planner",
                             "fxts_controller")
    assert s.graph["fxts_controller"].reads() == ("segway/state_estimate", "fxts/reference")
    assert s.graph["fxts_planner"].reads() == ("segway/boundary_state_estimate",)
    est = s.params["fxts_estimator"]
    # The estimator takes the plant's step, saturation and x0 and the planner's period (paper2: T = 0.25 s).
    assert (est["dt"], est["u_max"], est["period_s"], est["lockstep"]) == (1e-4, 25.0, 0.25, True)
    assert est["x0"] == s.params["segway_sim"]["x0"]
    # The plant waits for the sensor and the estimator (its readers), no longer for the controller.
    assert sorted(s.params["segway_sim"]["expected_readers"]) == ["fxts_estimator", "fxts_recorder", "segway_sensor"]
    assert est["expected_subscribers"] == [2, 2, 1]


def test_a_runs_params_file_runs_again_with_its_graph(tmp_path: Path) -> None:
    s = scenarios.load(_write(tmp_path, "fxts_launch: {base: paper1, estimator: true}\n"
                                        "segway_sensor: {ros__parameters: {gyro_std: 0.002, rate_hz: 500.0}}\n"))
    again = scenarios.load(_write(tmp_path, s.params_yaml()))
    assert again.graph == s.graph
    assert again.params == s.params


@pytest.mark.parametrize(("text", "sets", "words"), [
    ("fxts_launch: {base: paper1, estimator: yes please}\n", [], "estimator .* must be true or false"),
    ("fxts_launch: {base: paper1}\n", ["segway_sensor.gyro_std=1e-3"], "estimator: true adds it"),
    ("fxts_launch: {base: paper1, estimator: false}\nsegway_sensor: {ros__parameters: {gyro_std: 0.001}}\n", [],
     "estimator: true adds it"),
    ("fxts_launch: {base: paper1, estimator: true}\n", ["segway_sensor.rate_hz=4000.0"], "whole number of plant steps"),
    ("fxts_launch: {base: paper1, estimator: true}\n", ["segway_sensor.gyro_std=-1.0"], "gyro_std must be"),
    ("fxts_launch: {base: paper1, estimator: true}\n", ["fxts_estimator.dt=0.001"], "must equal segway_sim.dt"),
    ("fxts_launch: {base: paper1, estimator: true}\n", ["fxts_estimator.gyro_std=0.0"], "gyro_std must be finite and > 0"),
    ("fxts_launch: {base: paper1, estimator: true}\n", ["fxts_estimator.initial_std=[1, 1, 0, 1]"], "initial_std"),
])
def test_bad_values_are_refused_before_anything_starts(tmp_path: Path, text: str, sets: list[str], words: str) -> None:
    with pytest.raises(scenarios.ScenarioError, match=words):
        scenarios.load(_write(tmp_path, text), overrides=sets)
