"""Scenario 2 (the paper's Fig. 3 right) through the ROS graph: ``launch.py run --scenario paper2``.

The first period only (0.25 s, 2,500 plant steps in lockstep), FxT and the exponential baseline
run in parallel on their own ROS domains. Asserted from each run's summary.json: what the
single-process loop (``fxts_analysis.closed_loop``, the same nodes' cores as function calls)
predicts for 1T, and that the graph's x(T) is that loop's x(T) bit for bit (lockstep: the plant
integrates the same commands with the same arithmetic, so any difference is a protocol bug).

The graph's controller also answers the boundary state x(T) (under the plan made at 1T): 2,501
commands for 2,500 steps, and summary.json's max_abs_u counts that last one. The single-process
loop is therefore run for one step more (2,501 commands); its x(T) is row 2,500.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import judge, loop_settings

ROOT = Path(__file__).resolve().parents[2]
DURATION = 0.25  # one period of scenario 2
STEPS = 2500  # T / dt
MODES = ("fxt", "exponential")


@pytest.fixture(scope="module")
def graph_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    base = tmp_path_factory.mktemp("graph2")
    procs = {}
    for mode in MODES:
        argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper2", "--duration", str(DURATION),
                "--out", str(base / mode), "--no-plots", "--quiet", "--timeout", "90"]
        if mode != "fxt":
            argv += ["--set", f"fxts_controller.mode={mode}"]
        procs[mode] = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       start_new_session=True)
    out = {}
    try:
        for mode, p in procs.items():
            stdout, stderr = p.communicate(timeout=150)
            assert p.returncode == 0, f"{mode}: exit {p.returncode}\n{stdout}\n{stderr}"
            out[mode] = json.loads((base / mode / "summary.json").read_text())
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


@pytest.fixture(scope="module")
def core_runs() -> dict[str, tuple]:
    out = {}
    for mode in MODES:
        r = run_closed_loop(loop_settings("paper2", mode=mode, duration_s=DURATION + 1e-4))  # 2,501 commands
        out[mode] = (r, judge(r))
    return out


@pytest.mark.parametrize("mode", MODES)
def test_graph_state_at_T_is_the_single_process_state(graph_runs, core_runs, mode: str) -> None:
    s = graph_runs[mode]
    r, v = core_runs[mode]
    assert s["controller_mode"] == mode and s["steps"] == STEPS and s["periods_completed"] == 1
    assert s["messages_missing"] == {} and s["aborted"] is None
    assert len(r.u) == STEPS + 1
    assert s["final_state"] == [float(e) for e in r.x[STEPS]]  # bit-identical, not approximately
    assert s["max_dist_ratio"] == v.max_dist_ratio
    assert s["max_abs_u"] == float(np.max(np.abs(r.u)))  # including the command answered at x(T)
    assert s["first_mpc_infeasible_period"] == v.first_mpc_infeasible_period


def test_graph_fxt_back_in_XT_at_T_and_mpc_feasible(graph_runs) -> None:
    """The paper's claim for FxT: theta(T) = 0.4993 <= 0.5, the MPC feasible at 1T."""
    s = graph_runs["fxt"]
    assert s["final_state"][2] == pytest.approx(0.49931, abs=1e-5)
    assert s["periods"][0]["x_in_XT"] is True
    assert s["periods"][0]["mpc_feasible"] is True
    assert s["first_mpc_infeasible_period"] is None
    assert s["input_bound_met"] and not s["left_safe_set"]


def test_graph_exponential_outside_XT_at_T_and_mpc_infeasible(graph_runs) -> None:
    """The paper's claim for the exponential baseline: theta(T) = 0.5012 > 0.5, MPC infeasible at 1T."""
    s = graph_runs["exponential"]
    assert s["final_state"][2] == pytest.approx(0.50123, abs=1e-5)
    assert s["periods"][0]["x_in_XT"] is False
    assert s["periods"][0]["mpc_feasible"] is False
    assert s["first_mpc_infeasible_period"] == 1
    assert s["input_bound_met"] and not s["left_safe_set"]
