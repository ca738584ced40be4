"""Bad configuration: one clear line naming the parameter and the rule, before anything starts."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from rel_support import LAUNCH, PY, ROOT

from fxts_analysis import scenarios

BAD = [
    # (--set overrides, words the one-line message must contain)
    (["fxts_planner.c=0.7", "fxts_controller.c=0.7"], ["0 < c < d", "c = 0.7"]),
    (["fxts_planner.d=0.005", "fxts_controller.d=0.005"], ["0 < c < d"]),
    (["fxts_controller.mu=1.0"], ["fxts_controller.mu", "> 1"]),
    (["fxts_controller.mu=0.5"], ["fxts_controller.mu", "> 1"]),
    (["fxts_controller.k=0.0"], ["fxts_controller.k", "(0, 1)"]),
    (["fxts_controller.k=1.0"], ["fxts_controller.k", "(0, 1)"]),
    (["fxts_planner.period_s=0.0", "fxts_controller.period_s=0.0"], ["period", "> 0"]),
    (["fxts_planner.period_s=-0.2", "fxts_controller.period_s=-0.2"], ["period", "> 0"]),
    (["fxts_planner.period_s=0.20005", "fxts_controller.period_s=0.20005"], ["not a multiple", "segway_sim.dt"]),
    (["fxts_planner.period_s=0.3"], ["fxts_planner.period_s", "fxts_controller.period_s", "same T"]),
    # The other numbers every node must share, and the planner's share of the input.
    (["fxts_planner.c=0.004"], ["fxts_planner.c (0.004)", "fxts_controller.c (0.005)", "equal"]),
    (["fxts_controller.c=0.004"], ["fxts_planner.c (0.005)", "fxts_controller.c (0.004)", "equal"]),
    (["fxts_controller.d=0.5"], ["fxts_planner.d (0.6)", "fxts_controller.d (0.5)", "equal"]),
    (["segway_sim.u_max=20.0"], ["fxts_controller.u_max (25.0)", "segway_sim.u_max (20.0)", "equal"]),
    (["fxts_controller.u_max=30.0"], ["fxts_controller.u_max (30.0)", "segway_sim.u_max (25.0)", "equal"]),
    (["fxts_planner.um_max=25.5"], ["fxts_planner.um_max <= segway_sim.u_max", "25.5"]),
    (["fxts_planner.um_max=0.0"], ["fxts_planner.um_max"]),
    (["segway_sim.x0=[20.0, 0.0, 0.0, 0.0]"], ["segway_sim.x0", "X_T", "|p| = 20 > 10"]),
    (["segway_sim.x0=[0.0, 0.0, 0.4, 0.0]"], ["segway_sim.x0", "X_T", "|theta|"]),
    (["segway_sim.x0=[0.0, 0.0]"], ["segway_sim.x0", "4 finite numbers"]),
    (["fxts_controller.reference_timeout_s=-1"], ["fxts_controller.reference_timeout_s", "> 0"]),
    (["segway_sim.command_timeout_s=0"], ["segway_sim.command_timeout_s", "> 0"]),
    (["fxts_controller.mode=bogus"], ["fxts_controller.mode"]),
    (["segway_sim.dt=0.0"], ["segway_sim.dt"]),
    (["fxts_planner.horizon=0"], ["fxts_planner", "horizon"]),
    (["fxts_controller.nope=1"], ["unknown parameter fxts_controller.nope"]),
    (["nonode.mode=fxt"], ["unknown node 'nonode'"]),
    (["fxts_controller.mode"], ["malformed --set", "NODE.PARAM=VALUE"]),
    (["mode=fxt"], ["mode is a parameter of segway_sim and fxts_controller", "fxts_controller.mode="]),
    (["fxts_controller.mode="], ["malformed --set"]),
    (["segway_sim.x0=[1,"], ["malformed --set", "not valid YAML"]),
    (["fxts_controller.mu=abc"], ["fxts_controller.mu", "a number"]),
]


@pytest.mark.parametrize(("overrides", "words"), BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_configuration_is_one_line_naming_the_parameter_and_the_rule(overrides, words) -> None:
    with pytest.raises(scenarios.ScenarioError) as exc:
        scenarios.load("paper1", overrides=overrides)
    text = str(exc.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


def test_unknown_scenario_and_the_good_ones() -> None:
    with pytest.raises(scenarios.ScenarioError, match="unknown scenario 'paper3' \\(did you mean 'paper2'\\?\\).*paper1, paper2"):
        scenarios.load("paper3")
    for name in ("paper1", "paper2"):
        scenarios.load(name)
    scenarios.load("paper1", overrides=["segway_sim.x0=[0.0, 0.0, 0.0, 0.0]", "fxts_controller.k=0.5"])
    # The shared numbers changed together, and u_m's bound up to the whole input, are accepted.
    scenarios.load("paper1", overrides=["fxts_planner.c=0.01", "fxts_controller.c=0.01", "fxts_planner.d=0.5",
                                        "fxts_controller.d=0.5", "segway_sim.u_max=20.0",
                                        "fxts_controller.u_max=20.0", "fxts_planner.um_max=20.0"])


def test_scenario_defaults_are_the_nodes_own_parameter_tables() -> None:
    import fxts_controller.node
    import fxts_planner.node
    import segway_sim.node

    sc = scenarios.load("paper1")
    for node, module in (("segway_sim", segway_sim.node), ("fxts_controller", fxts_controller.node),
                         ("fxts_planner", fxts_planner.node)):
        assert sc.defaults[node] == {p.name: p.default for p in module.PARAMS}, node
    # paper1.yaml leaves these out: they run with the node's default (once a stale copy said
    # alpha_rule "paper" and reference_timeout_s 10).
    ctl = {p.name: p.default for p in fxts_controller.node.PARAMS}
    for name in ("alpha_rule", "reference_timeout_s"):
        assert name not in sc.params["fxts_controller"]
        assert sc.value("fxts_controller", name) == ctl[name]


@pytest.mark.parametrize(("args", "needle"), [
    (["--scenario", "paper1", "--set", "fxts_controller.mu=1.0"], "fxts_controller.mu must be > 1"),
    (["--scenario", "paper1", "--set", "segway_sim.x0=[0.0,0.0,0.5,0.0]"], "must lie in X_T"),
    (["--scenario", "nope"], "unknown scenario 'nope'"),
])
def test_launcher_refuses_before_starting_anything(tmp_path: Path, args, needle) -> None:
    out = tmp_path / "out"
    cp = subprocess.run([PY, str(LAUNCH), "run", *args, "--out", str(out)], cwd=ROOT, capture_output=True,
                        text=True, timeout=60)
    assert cp.returncode == 2
    lines = cp.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], cp.stderr
    assert not (out / "logs").exists() and not (out / "run.mcap").exists()  # nothing was started
