"""``launch.py sweep`` on Dask distributed: a running scheduler gives the local run's results, a killed
sweep resumes where it stopped, a results file of another sweep is refused (small sweeps, Python loop)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
# 12 initial conditions x 2 modes of 0.4 s (2 periods): about 30 ms a run in the Python loop.
SMALL = ("--n", "12", "--modes", "fxt", "exponential", "--duration", "0.4", "--loop", "python")


def _sweep(out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), "sweep", *SMALL, "--out", str(out), *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)


def _runs(out: Path) -> list[dict]:
    return json.loads((out / "sweep.json").read_text())["runs"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """The uninterrupted local run (two worker processes)."""
    out = tmp_path_factory.mktemp("reference")
    cp = _sweep(out, "--workers", "2")
    assert cp.returncode == 0, cp.stderr
    assert "24 runs of 0.4 s on 2 local workers" in cp.stderr and "[sweep] 24 / 24 runs" in cp.stderr
    return _runs(out)


def test_a_running_scheduler_with_two_workers_gives_the_local_results(tmp_path: Path, reference: list[dict]) -> None:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        cp = _sweep(tmp_path, "--scheduler", cluster.scheduler_address)
        assert cp.returncode == 0, cp.stderr
        assert f"on the Dask scheduler {cluster.scheduler_address}" in cp.stderr
        # Both worker processes ran points (each built its own planner), and neither needed ROS.
        built = client.run(lambda: len(__import__("fxts_analysis.sweep").sweep._PLANNERS))
        assert len(built) == 2 and all(n >= 1 for n in built.values()), built
        assert not any(client.run(lambda: "rclpy" in __import__("sys").modules).values())
    runs = _runs(tmp_path)
    assert [(r["mode"], r["index"]) for r in runs] == [(r["mode"], r["index"]) for r in reference]
    assert runs == reference


def test_a_killed_sweep_resumes_where_it_stopped(tmp_path: Path, reference: list[dict]) -> None:
    cmd = [sys.executable, str(ROOT / "launch.py"), "sweep", *SMALL, "--out", str(tmp_path), "--workers", "1"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    results = tmp_path / "points.jsonl"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_text().count("\n") >= 4:  # the header and three runs
                break
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its local cluster's processes
        proc.wait()
    kept = results.read_text().count("\n") - 1
    assert 3 <= kept < 24, f"{kept} runs were kept: the kill must land mid-sweep"
    with results.open("a") as fh:  # and a line torn by a kill in mid-write
        fh.write('{"key": ["fxt", 11], "result": {"ind')
    cp = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)
    assert cp.returncode == 0, cp.stderr
    assert f"resuming: {kept} of 24 runs already done" in cp.stderr
    assert _runs(tmp_path) == reference
    lines = results.read_text().splitlines()
    assert len(lines) == 25 and len({json.dumps(json.loads(x)["key"]) for x in lines[1:]}) == 24


def test_a_results_file_of_another_sweep_is_refused(tmp_path: Path) -> None:
    (tmp_path / "points.jsonl").write_text(json.dumps({"identity": {"command": "sweep", "seed": 5}}) + "\n")
    cp = _sweep(tmp_path)
    assert cp.returncode == 2
    last = cp.stderr.strip().splitlines()[-1]
    assert "holds the results of another run" in last and "Traceback" not in cp.stderr
    cp = _sweep(tmp_path / "fresh", "--scheduler", "no-port-here")
    assert cp.returncode == 2 and "cannot reach the Dask scheduler at 'no-port-here'" in cp.stderr
    # OSQP is not compiled: asked to compile it, the sweep refuses before it starts.
    osqp = tmp_path / "osqp.yaml"
    scenario = yaml.safe_load((ROOT / "src/fxts_analysis/config/paper1.yaml").read_text())
    scenario["fxts_controller"]["ros__parameters"]["solver"] = "osqp"
    osqp.write_text(yaml.safe_dump(scenario))
    cp = _sweep(tmp_path / "osqp", "--scenario", str(osqp), "--loop", "compiled")
    assert cp.returncode == 2 and cp.stderr.strip().splitlines() == [
        "launch.py sweep: --loop compiled covers the closed-form QP only (not solver=osqp): use --loop auto or python"]


def test_ctrl_c_stops_the_sweep_with_one_line_and_keeps_the_finished_runs(tmp_path: Path) -> None:
    cmd = [sys.executable, str(ROOT / "launch.py"), "sweep", *SMALL, "--out", str(tmp_path), "--workers", "2"]
    # SIGINT as a terminal's Ctrl-C delivers it: to the whole process group (the local cluster's too).
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    results = tmp_path / "points.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 3:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == (
        f"launch.py sweep: interrupted; the finished runs are kept in {results}: run the same command again to resume")
    assert results.read_text().count("\n") - 1 >= 2


def test_a_run_that_fails_on_its_worker_is_named_in_one_line(tmp_path: Path) -> None:
    from fxts_analysis.engine import PointError, run_points

    with pytest.raises(PointError, match=r'^run \["zero"\] failed: ZeroDivisionError: integer division or modulo by zero$'):
        run_points(divmod, [(["one"], 1), (["zero"], 0)], shared=1, out_dir=tmp_path, identity={"test": 1},
                   workers=1, scheduler=None, progress=lambda *_: None)
    lines = (tmp_path / "points.jsonl").read_text().splitlines()
    assert json.loads(lines[0]) == {"identity": {"test": 1}}
    assert all(json.loads(x) == {"key": ["one"], "result": [1, 0]} for x in lines[1:])
