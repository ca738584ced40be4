"""Numbers as people write them, everywhere a number is read, and non-finite values named.

``1e-4`` (no dot) is a string to YAML 1.1, so ``--set segway_sim.dt=1e-4`` was refused as "not a
number" and a study file's ``w_delta: 1e-2`` failed inside a comparison. The same forms must be
numbers in ``--set``, scenario files, study files and a node's ``-p`` overrides; ``.nan`` and
``.inf`` are refused with the parameter's name. A value several nodes share is set on each by one
``--set NAME=VALUE``.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest
from rel_support import LAUNCH, PY, ROOT

from fxts_analysis import scenarios, study

FORMS = [("1e-4", 1e-4), ("-1e-4", -1e-4), ("1E3", 1000.0), (".5", 0.5), ("2.5e+3", 2500.0), ("5.", 5.0),
         ("+1e-2", 0.01), ("1.0e-4", 1e-4)]


@pytest.mark.parametrize(("text", "value"), FORMS)
def test_every_written_form_is_a_number_in_yaml_and_as_text(text: str, value: float) -> None:
    from fxts_ros.numbers import as_number, load_yaml

    assert load_yaml(text) == pytest.approx(value) and isinstance(load_yaml(text), float)
    assert load_yaml(f"x: [{text}, 1]") == {"x": [pytest.approx(value), 1]}
    assert as_number(text) == pytest.approx(value)
    for word in ("fxt", "1e", "e5", ".", "1.2.3", "true"):
        assert as_number(word) is None, word
    assert load_yaml("mode: fxt") == {"mode": "fxt"} and load_yaml("flag: true") == {"flag": True}


def test_set_takes_the_numbers_the_readme_writes() -> None:
    sc = scenarios.load("paper1", overrides=["segway_sim.dt=1e-4", "fxts_controller.w_delta=1E-2",
                                             "fxts_controller.slack_floor=.5"])
    assert sc.params["segway_sim"]["dt"] == 1e-4
    assert sc.params["fxts_controller"]["w_delta"] == 0.01
    assert sc.params["fxts_controller"]["slack_floor"] == 0.5
    with pytest.raises(scenarios.ScenarioError) as exc:  # a number, and the rule it breaks
        scenarios.load("paper1", overrides=["segway_sim.dt=-1e-4"])
    assert str(exc.value) == "segway_sim.dt must be a positive whole number of nanoseconds, got -0.0001"
    # A number where a rule's name or a number is taken is its text.
    sc = scenarios.load("paper2", overrides=["fxts_controller.mode=exponential", "fxts_controller.exp_rate_rule=1e1"])
    assert sc.params["fxts_controller"]["exp_rate_rule"] == "10.0"


def test_a_scenario_file_takes_them_too(tmp_path: Path) -> None:
    f = tmp_path / "mine.yaml"
    f.write_text("fxts_launch: {base: paper1, duration_s: 1e0}\n"
                 "segway_sim:\n  ros__parameters:\n    dt: 1e-4\n    x0: [-1e0, 0, 1e-1, 3e-1]\n"
                 "fxts_controller:\n  ros__parameters:\n    w_delta: 1e-2\n")
    sc = scenarios.load(str(f))
    assert sc.duration_s == 1.0 and sc.params["segway_sim"]["dt"] == 1e-4
    assert sc.params["segway_sim"]["x0"] == [-1.0, 0.0, 0.1, 0.3]
    assert sc.params["fxts_controller"]["w_delta"] == 0.01


def test_a_study_file_takes_them_too(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("cases: [{name: sc1, scenario: paper1, duration_s: 2e-1}]\n"
                 "grid: {controller.w_delta: [1e-3, 1e-2]}\n")
    s = study.load(f)
    assert s.labels == ("controller.w_delta=0.001", "controller.w_delta=0.01")
    assert [ls.controller.w_delta for ls in s.settings.values()] == [1e-3, 1e-2]
    f.write_text("cases: [{name: sc1, scenario: paper1}]\nsets: [{label: bad, controller: {w_delta: .nan}}]\n")
    with pytest.raises(study.StudyError, match=r"controller.w_delta of set 'bad' .* must be finite, got nan"):
        study.load(f)


@pytest.mark.parametrize(("override", "text"), [
    ("segway_sim.dt=.nan", "--set 'segway_sim.dt=.nan': segway_sim.dt must be finite, got nan"),
    ("fxts_controller.u_max=.nan", "--set 'fxts_controller.u_max=.nan': fxts_controller.u_max must be finite, got nan"),
    ("fxts_planner.c=.inf", "--set 'fxts_planner.c=.inf': fxts_planner.c must be finite, got inf"),
    ("fxts_controller.w_delta=-.inf", "--set 'fxts_controller.w_delta=-.inf': fxts_controller.w_delta must be finite, "
     "got -inf"),
    ("segway_sim.x0=[.nan, 0, 0, 0]", "--set 'segway_sim.x0=[.nan, 0, 0, 0]': segway_sim.x0 must be finite numbers, "
     "got [nan, 0.0, 0.0, 0.0]"),
    # A shared value is named as it was written, with the nodes it was set on.
    ("c=.nan", "--set 'c=.nan': c must be finite, got nan (the value fxts_planner and fxts_controller share)"),
    ("u_max=abc", "--set 'u_max=abc': u_max must be a number, got 'abc' (the value segway_sim and fxts_controller "
     "share)"),
    ("dt=.inf", "--set 'dt=.inf': dt must be finite, got inf"),  # one node's parameter, written without the node
])
def test_a_non_finite_value_is_named_as_such(override: str, text: str) -> None:
    with pytest.raises(scenarios.ScenarioError) as exc:
        scenarios.load("paper1", overrides=[override])
    assert str(exc.value) == text


def test_one_set_of_a_shared_value_sets_it_on_every_node_that_holds_it() -> None:
    sc = scenarios.load("paper1", overrides=["c=0.01", "d=0.5", "u_max=20", "period_s=0.25"])
    for node in ("fxts_planner", "fxts_controller"):
        assert (sc.params[node]["c"], sc.params[node]["d"], sc.params[node]["period_s"]) == (0.01, 0.5, 0.25)
    assert sc.params["segway_sim"]["u_max"] == sc.params["fxts_controller"]["u_max"] == 20.0
    assert scenarios.load("paper1", overrides=["dt=1e-3"]).params["segway_sim"]["dt"] == 1e-3  # one node has it
    # Set on one node only: refused, saying how to set both.
    with pytest.raises(scenarios.ScenarioError) as exc:
        scenarios.load("paper1", overrides=["fxts_controller.c=0.01"])
    assert "--set c=VALUE sets it on fxts_planner and fxts_controller" in str(exc.value)
    with pytest.raises(scenarios.ScenarioError, match="--set u_max=VALUE sets it on segway_sim and fxts_controller"):
        scenarios.load("paper1", overrides=["segway_sim.u_max=20"])
    # Two nodes' parameters of one name that are not one value need the node; a typo the nearest.
    with pytest.raises(scenarios.ScenarioError, match="mode is a parameter of segway_sim and fxts_controller"):
        scenarios.load("paper1", overrides=["mode=exponential"])
    with pytest.raises(scenarios.ScenarioError, match="unknown parameter 'w_detla'.*did you mean 'w_delta'"):
        scenarios.load("paper1", overrides=["w_detla=1e-2"])


def test_the_launcher_refuses_a_non_finite_value_in_one_line() -> None:
    cp = subprocess.run([PY, str(LAUNCH), "run", "--scenario", "paper1", "--out", "/nonexistent/never",
                         "--set", "segway_sim.dt=.nan"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2 and cp.stderr == "launch.py: --set 'segway_sim.dt=.nan': segway_sim.dt must be finite, got nan\n", cp.stderr


@pytest.fixture
def ros_node(ros_domain: int):
    """A fresh rclpy context; ``make(name, *ros_args)`` creates a node with those arguments."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    nodes = []

    def make(name: str, *ros_args: str):
        node = rclpy.create_node(name, context=ctx, cli_args=["--ros-args", *ros_args],
                                 start_parameter_services=False, enable_rosout=False)
        nodes.append(node)
        return node

    try:
        yield make
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_nodes_p_overrides_take_numbers_as_written_and_say_when_one_is_not(ros_node) -> None:
    from fxts_controller.parameters import PARAMS

    from fxts_ros.params import declare

    values = declare(ros_node("fxts_controller", "-p", "c:=1", "-p", 'w_delta:="1e-2"', "-p", "d:=1e-1",
                              "-p", "exp_rate_rule:=10.5", "-p", "barrier_weights:=[10, 1, 10, 1]"),
                     PARAMS, managed=True)
    assert values["c"] == 1.0 and isinstance(values["c"], float)  # an integer where a double is declared
    assert values["w_delta"] == 0.01 and values["d"] == 0.1
    assert values["exp_rate_rule"] == "10.5"
    assert values["barrier_weights"] == [10.0, 1.0, 10.0, 1.0]
    for arg, text in (("c:=.nan", "fxts_controller.c must be finite, got nan"),
                      ("c:=abc", "fxts_controller.c must be a number, got 'abc'"),
                      ("barrier_weights:=[a, b]", "fxts_controller.barrier_weights must be a list of numbers")):
        with pytest.raises(ValueError) as exc:
            declare(ros_node("fxts_controller", "-p", arg), PARAMS, managed=True)
        assert str(exc.value).startswith(text), str(exc.value)
    assert math.isfinite(values["mu"])
