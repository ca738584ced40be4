"""The robust profile through the ROS graph: ``launch.py run --scenario robust1 --duration 0.4``.

Two periods of scenario 1 (4,000 plant steps in lockstep) under the profile's deviations, which
reach the nodes as their parameters (``fxts_controller.reference``, ``fxts_controller.slack_floor``,
``fxts_planner.reset_weight_c2``); the controller node computes the moving reference's time from
the state's and the plan's stamps. summary.json's verdict must be the single-process loop's, and
its x(2T) that loop's bit for bit. As in test_graph_scenario2, the graph's controller also
answers the final boundary state, so the single-process loop runs one step more.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import judge, loop_settings

ROOT = Path(__file__).resolve().parents[2]
DURATION = 0.4
STEPS = 4000


def test_robust_profile_through_the_graph_gives_the_single_process_verdict(tmp_path: Path) -> None:
    argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "robust1", "--duration", str(DURATION),
            "--out", str(tmp_path / "run"), "--no-plots", "--quiet", "--timeout", "120"]
    p = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)
    assert p.returncode == 0, f"exit {p.returncode}\n{p.stdout}\n{p.stderr}"
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    r = run_closed_loop(loop_settings("robust1", duration_s=DURATION + 1e-4))
    v = judge(r)
    assert s["steps"] == STEPS and s["periods_completed"] == 2
    assert s["messages_missing"] == {} and s["aborted"] is None
    assert s["final_state"] == [float(e) for e in r.x[STEPS]]  # bit-identical
    assert s["periodic_safety"] is v.periodic_safety is True
    assert s["max_dist_ratio"] == v.max_dist_ratio
    assert s["max_dist_ratio"] < 1.0
    assert s["first_mpc_infeasible_period"] is None and v.first_mpc_infeasible_period is None
    assert s["max_abs_u"] == float(np.max(np.abs(r.u)))
