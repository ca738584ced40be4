"""``launch.py run`` refuses what would go wrong before anything starts: one line, exit 2.

An output directory that holds an earlier run (without ``--force``), one that cannot be created
or written, a timeout that is not a positive number, and scenario files with a mistyped key at
any level (each error names the key and the nearest known one).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch.py"


def _run(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(LAUNCH), "run", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def _refused(cp: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert cp.returncode == 2, cp.stdout + cp.stderr
    lines = cp.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in cp.stderr, cp.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "[launch]" not in cp.stdout  # nothing started


def test_an_earlier_run_in_out_is_refused_and_replaced_whole_with_force(tmp_path: Path) -> None:
    out = tmp_path / "run"
    first = _run("--scenario", "paper1", "--out", out, "--duration", "0.2", "--quiet")
    assert first.returncode == 0, first.stderr
    (out / "report.md").write_text("stale report of the first run")
    before = json.loads((out / "summary.json").read_text())
    again = _run("--scenario", "paper2", "--out", out, "--duration", "0.25", "--no-plots", "--quiet")
    _refused(again, f"--out {out} holds an earlier run", "--force")
    assert json.loads((out / "summary.json").read_text()) == before  # untouched
    (out / "notes.txt").write_text("mine")  # a file of the user's own is not a run's
    forced = _run("--scenario", "paper2", "--out", out, "--duration", "0.25", "--no-plots", "--quiet", "--force")
    assert forced.returncode == 0, forced.stderr
    assert json.loads((out / "summary.json").read_text())["scenario"] == "paper2"
    # Nothing of the first run is left beside the second (it made plots; the second did not), and
    # the user's own file is.
    assert not (out / "report.md").exists() and not (out / "fig2.png").exists()
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("case", ["a file", "below a file", "read-only", "in /proc"])
def test_an_output_directory_that_cannot_be_used_is_named_with_the_reason(tmp_path: Path, case: str) -> None:
    f = tmp_path / "plain.txt"
    f.write_text("x")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    out, reason = {
        "a file": (f, "exists and is not a directory"),
        "below a file": (f / "sub", "cannot create the directory"),
        "read-only": (ro / "sub", "cannot"),
        "in /proc": (Path("/proc/fxts-no-such-dir"), "cannot create the directory"),
    }[case]
    if case == "read-only" and os.geteuid() == 0:
        # root writes anywhere but on a read-only file system: /proc/sys is one.
        out = Path("/proc/sys/fxts-out")
    try:
        _refused(_run("--scenario", "paper1", "--out", out, "--duration", "0.2"), f"--out {out}", reason)
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize("value", ["-5", "0", "nan", "inf"])
def test_a_timeout_that_is_not_a_positive_number_is_refused_up_front(tmp_path: Path, value: str) -> None:
    _refused(_run("--scenario", "paper1", "--out", tmp_path / "o", "--timeout", value), "--timeout", value)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("text", "needles"), [
    ("segway_sim:\n  ros_parameters:\n    dt: 0.001\n", ["segway_sim.ros_parameters", "'ros__parameters'"]),
    ("fxts_launch:\n  duraton_s: 1.0\n", ["fxts_launch.duraton_s", "'duration_s'"]),
    ("segway_sm:\n  ros__parameters: {}\n", ["unknown node 'segway_sm'", "'segway_sim'"]),
    ("fxts_controller:\n  ros__parameters:\n    slak_floor: 1.0\n", ["fxts_controller.slak_floor", "'slack_floor'"]),
])
def test_a_mistyped_scenario_key_at_any_level_names_the_nearest_known_one(
    tmp_path: Path, text: str, needles: list[str]
) -> None:
    scenario = tmp_path / "mine.yaml"
    scenario.write_text(text)
    _refused(_run("--scenario", scenario, "--out", tmp_path / "o"), *needles)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("args", "needles"), [
    (["--component", "fxts_controller=fxts_ros.component:Component"], ["fxts_controller is a managed node", "ManagedComponent"]),
    (["--remote", "fxts_planner", "--component", "fxts_planner=fxts_planner.node:PlannerNode"], ["--remote puts fxts_planner"]),
    (["--namespace", "robot1"], ["--namespace 'robot1'", "/robot1"]),
    (["--remote", "segway_sim"], ["segway_sim"]),
])
def test_a_node_that_this_run_cannot_drive_is_refused_up_front(tmp_path: Path, args: list[str], needles: list[str]) -> None:
    cp = _run("--scenario", "paper1", "--out", tmp_path / "o", *args)
    assert cp.returncode == 2, cp.stdout + cp.stderr
    assert "Traceback" not in cp.stderr and "[launch]" not in cp.stdout, cp.stderr
    for needle in needles:
        assert needle in cp.stderr, cp.stderr


def test_a_domain_id_in_use_is_the_users_input_and_names_the_run_that_holds_it(tmp_path: Path) -> None:
    from fxts_ros.domain import reserve_domain_id

    other = tmp_path / "other-run"
    with reserve_domain_id(note={"out": str(other), "scenario": "paper2", "started": 0, "namespace": "/"}) as d:
        cp = _run("--scenario", "paper1", "--out", tmp_path / "o", "--domain-id", str(d), "--duration", "0.2")
    _refused(cp, f"ROS domain id {d} is in use", f"the run of paper2 writing {other}", "--namespace")
    assert not (tmp_path / "o" / "logs").exists()


def test_run_help_and_the_synopsis_list_every_built_in_scenario() -> None:
    from fxts_analysis.scenarios import builtin_names

    names = builtin_names()
    assert {"paper1", "paper2", "robust1", "robust2"} <= set(names)
    cp = subprocess.run([sys.executable, str(LAUNCH), "run", "--help"], cwd=ROOT, capture_output=True, text=True,
                        timeout=60)
    flat = " ".join(cp.stdout.split())
    assert all(name in flat for name in names), cp.stdout
    text = (ROOT / "docs" / "interfaces.md").read_text()
    synopsis = next(part.split()[0] for part in text.split(".venv/bin/python launch.py run --scenario ")[1:])
    assert synopsis.split("|") == [*names, "FILE.yaml"], synopsis
