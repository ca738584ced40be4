"""``launch.py sweep``: the single-process sweep behind the launcher's command line (tiny run)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _launch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=False)


def test_sweep_subcommand_runs_and_reports_progress(tmp_path: Path) -> None:
    cp = _launch("sweep", "--n", "2", "--modes", "fxt", "--duration", "0.4", "--workers", "1", "--out", str(tmp_path))
    assert cp.returncode == 0, cp.stderr
    assert "[sweep] 2 / 2 runs" in cp.stderr  # the last count is said, whatever the pace of the lines
    assert "[sweep] fxt: periodically safe" in cp.stdout
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert doc["n"] == 2 and len(doc["runs"]) == 2 and doc["periods"] == 2
    assert (tmp_path / "sweep.png").is_file()


def test_sweep_subcommand_help_and_errors() -> None:
    cp = _launch("sweep", "--help")
    assert cp.returncode == 0 and "usage: launch.py sweep" in cp.stdout
    cp = _launch("sweep", "--scenario", "no_such_scenario", "--n", "1")
    assert cp.returncode == 2 and "no_such_scenario" in cp.stderr
    cp = _launch("sweep", "--n", "0")
    assert cp.returncode == 2
    cp = _launch("run", "--scenario", "paper1", "--out", "x", "--no-such-option")
    assert cp.returncode == 2 and "unrecognized arguments: --no-such-option" in cp.stderr


@pytest.mark.parametrize(("args", "line"), [
    (["--duration", "nan"], "--duration must be a positive, finite number of simulated seconds, got nan"),
    (["--duration", "-1"], "--duration must be a positive, finite number of simulated seconds, got -1"),
    (["--duration", "inf"], "--duration must be a positive, finite number of simulated seconds, got inf"),
    (["--sub-box", "2", "0", "0", "0"], "--sub-box takes fractions of the X_T half-widths, each in [0, 1], got 2 0 0 0"),
])
def test_sweep_refuses_bad_numbers_before_it_starts(tmp_path: Path, args: list[str], line: str) -> None:
    # They reached the workers: Dask's tracebacks, exit 1, and a results file that blocked --out.
    cp = _launch("sweep", "--n", "4", *args, "--out", str(tmp_path / "s"))
    assert cp.returncode == 2 and cp.stderr == f"launch.py sweep: {line}\n", cp.stderr
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(("radius", "expected"), [(0.0, None), (0.003, 0.003)])
def test_sweep_maps_the_reset_radius_parameter_like_the_node(tmp_path: Path, radius: float, expected) -> None:
    from fxts_analysis.sweep import loop_settings

    path = tmp_path / "rr.yaml"
    path.write_text("segway_sim: {ros__parameters: {x0: [-1.0, 0.0, 0.1, 0.3]}}\n"
                    f"fxts_planner: {{ros__parameters: {{reset_radius: {radius}}}}}\n")
    assert loop_settings(str(path)).planner.reset_radius == expected


def _verdict(**kw):
    from fxts_analysis.safety import SafetyVerdict

    base = dict(periodic_safety=True, max_dist_ratio=0.5, max_abs_u=1.0, left_safe_set=False, left_target_set=False,
                first_mpc_infeasible_period=None, periods=[])
    return SafetyVerdict(**{**base, **kw})


def test_outcome_names() -> None:
    """Not periodically safe for any reason but MPC infeasibility or leaving X, not only a ratio > 1."""
    from fxts_analysis.sweep import OUTCOMES, outcome

    assert OUTCOMES == ("safe", "not_periodically_safe", "mpc_infeasible", "left_X")
    assert outcome(_verdict()) == "safe"
    # every ratio <= 1, but x(iT) left X_T (or |u| > u_max): not periodically safe
    assert outcome(_verdict(periodic_safety=False, left_target_set=True)) == "not_periodically_safe"
    assert outcome(_verdict(periodic_safety=False, max_dist_ratio=1.5)) == "not_periodically_safe"
    assert outcome(_verdict(periodic_safety=False, first_mpc_infeasible_period=3)) == "mpc_infeasible"
    assert outcome(_verdict(periodic_safety=False, left_safe_set=True, first_mpc_infeasible_period=3)) == "left_X"
