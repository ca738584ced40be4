"""The optimised graph loses nothing: lockstep runs of scenario 1 through the launcher record the
single-process loop's trajectory bit for bit, composed in one container (twice: the runs are
bit-identical) and with one process per node.

The hot paths (the container's in-process delivery and its own CDR layouts, the planner's raw
CDR through DDS, docs/performance.md) only change how messages move; every number must still be
the one the ROS-free core computes
(``fxts_analysis.closed_loop``, the same cores as function calls). The graph's controller also
answers the final state, so the single-process loop runs one step more and its extra state is
ignored. A run of the robust profile checks the same for the barrier on the moving reference: the
nodes' compiled kernels, one call a step, against the compiled loop's one call a period; runs with the
plant's realism on (an input delay, model mismatch, a seeded disturbance) check the plant object the
node and the loop share.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.period_stats import numbers_of_loop
from fxts_analysis.summary import load_run
from fxts_analysis.sweep import loop_settings

ROOT = Path(__file__).resolve().parents[2]
DURATION = 0.4  # two periods of scenario 1
STEPS = 4000  # DURATION / dt


# composed, composed again, one process per node, and a grouping that mixes in-process and DDS
# delivery on the same topics (the planner and the recorder in other processes than the plant).
RUNS = ((), (), ("--isolated",),
        ("--group", "fxts_recorder,fxts_planner", "--group", "segway_sim,fxts_controller"))


@pytest.fixture(scope="module")
def graph_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[dict, object]]:
    base = tmp_path_factory.mktemp("determinism")
    procs = []
    for i, options in enumerate(RUNS):
        argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper1", "--duration", str(DURATION),
                "--out", str(base / f"run{i}"), "--no-plots", "--quiet", "--timeout", "120", *options]
        procs.append(subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                      start_new_session=True))
    out = []
    try:
        for i, p in enumerate(procs):
            stdout, stderr = p.communicate(timeout=180)
            assert p.returncode == 0, f"run {i}: exit {p.returncode}\n{stdout}\n{stderr}"
            summary = json.loads((base / f"run{i}" / "summary.json").read_text())
            out.append((summary, load_run(base / f"run{i}" / "run.mcap")))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


@pytest.fixture(scope="module")
def core():
    return run_closed_loop(loop_settings("paper1", duration_s=DURATION + 1e-4))


def _series(run) -> dict[str, np.ndarray]:
    s, c = np.argsort(run.state_step, kind="stable"), np.argsort(run.cmd_step, kind="stable")
    return {"state_step": run.state_step[s], "x": run.x[s], "u_applied": run.u_applied[s],
            "cmd_step": run.cmd_step[c], "u": run.u[c], "u_l": run.u_l[c], "h": run.h, "qp_status": run.qp_status}


def test_every_message_recorded_in_each_composition(graph_runs) -> None:
    assert [summary["composition"] for summary, _run in graph_runs] == [
        {"fxts_container": ["fxts_recorder", "segway_sim", "fxts_planner", "fxts_controller"]}] * 2 + [
        {n: [n] for n in ("fxts_recorder", "segway_sim", "fxts_planner", "fxts_controller")},
        {"fxts_container_1": ["fxts_recorder", "fxts_planner"], "fxts_container_2": ["segway_sim", "fxts_controller"]}]
    for summary, _run in graph_runs:
        assert summary["steps"] == STEPS
        assert summary["messages_missing"] == {}
        assert summary["messages_recorded"]["/segway/state"] == STEPS + 1
        for topic, n in summary["messages_published"].items():
            assert summary["messages_recorded"][topic] == n, topic


@pytest.mark.parametrize("which", [0, 2, 3], ids=["composed", "isolated", "grouped"])
def test_graph_trajectory_is_the_single_process_trajectory(graph_runs, core, which: int) -> None:
    _summary, run = graph_runs[which]
    g = _series(run)
    assert np.array_equal(g["state_step"], np.arange(STEPS + 1))
    assert np.array_equal(g["cmd_step"], np.arange(STEPS + 1))
    assert len(core.u) == STEPS + 1
    # Bit for bit: array_equal on float64, no tolerance.
    assert np.array_equal(g["x"], core.x[: STEPS + 1])
    assert np.array_equal(g["u"], core.u)
    assert np.array_equal(g["u_l"], core.u_l)
    assert np.array_equal(g["u_applied"][1:], core.u[:STEPS])
    assert np.array_equal(g["h"], core.h)
    assert np.array_equal(g["qp_status"], core.qp_status)


@pytest.mark.parametrize("other", [1, 2, 3], ids=["composed_again", "isolated", "grouped"])
def test_graph_runs_are_bit_identical(graph_runs, other: int) -> None:
    a, b = (_series(graph_runs[i][1]) for i in (0, other))
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    ref_a, ref_b = graph_runs[0][1].references, graph_runs[other][1].references
    assert ref_a.keys() == ref_b.keys() == {0, 1, 2}
    for i in ref_a:
        for key in ("z_reset", "z_target", "u_m", "feasible", "status"):
            assert ref_a[i][key] == ref_b[i][key], (i, key)


def test_graph_on_the_moving_reference_is_the_single_process_trajectory(tmp_path) -> None:
    """The robust profile (the barrier on the plan's moving reference): the nodes' compiled kernels, step
    by step through the graph, give the compiled loop's trajectory, one call a period, bit for bit."""
    argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "robust1", "--duration", str(DURATION),
            "--out", str(tmp_path / "run"), "--no-plots", "--quiet", "--timeout", "120"]
    cp = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)
    assert cp.returncode == 0, f"exit {cp.returncode}\n{cp.stdout}\n{cp.stderr}"
    g = _series(load_run(tmp_path / "run" / "run.mcap"))
    core = run_closed_loop(loop_settings("robust1", duration_s=DURATION + 1e-4))
    assert np.array_equal(g["state_step"], np.arange(STEPS + 1))
    for key, want in (("x", core.x[: STEPS + 1]), ("u", core.u), ("u_l", core.u_l), ("h", core.h),
                      ("qp_status", core.qp_status)):
        assert np.array_equal(g[key], want), key


REALISM = {"input_delay_s": 5e-4, "mismatch_gravity": 1.05, "mismatch_input_gain": 0.95, "disturbance": "noise",
           "disturbance_bound": [0.5, 2.0], "disturbance_hold_s": 1e-3, "disturbance_seed": 7}
"""One configuration of the plant's realism: a 5-step input delay, two mismatch factors, seeded noise."""


@pytest.mark.parametrize("options", [(), ("--isolated",)], ids=["composed", "isolated"])
def test_graph_with_the_plants_realism_is_the_single_process_trajectory(tmp_path, options) -> None:
    """The node's plant and the loop's are one object (segway_sim.plant): with the delay, the mismatch and
    the disturbance on, the graph records the single-process loop's trajectory bit for bit, and the
    summary states the plant's true values."""
    sets = [a for k, v in REALISM.items() for a in ("--set", f"segway_sim.{k}={json.dumps(v)}")]
    argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper1", "--duration", str(DURATION),
            "--out", str(tmp_path / "run"), "--no-plots", "--quiet", "--timeout", "120", *sets, *options]
    cp = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)
    assert cp.returncode == 0, f"exit {cp.returncode}\n{cp.stdout}\n{cp.stderr}"
    g = _series(load_run(tmp_path / "run" / "run.mcap"))
    settings = loop_settings("paper1", duration_s=DURATION + 1e-4, plant=REALISM)
    core = run_closed_loop(settings)
    assert np.array_equal(g["state_step"], np.arange(STEPS + 1))
    for key, want in (("x", core.x[: STEPS + 1]), ("u", core.u), ("u_l", core.u_l), ("h", core.h),
                      ("qp_status", core.qp_status)):
        assert np.array_equal(g[key], want), key
    # The delayed command is the one recorded as applied: 0 V over the first 5 steps, then step k - 5's.
    assert np.array_equal(g["u_applied"][1:], core.u_applied[:STEPS])
    assert np.array_equal(g["u_applied"][1:6], np.zeros(5))
    assert np.array_equal(g["u_applied"][6:], g["u"][: STEPS - 5])
    plant = json.loads((tmp_path / "run" / "summary.json").read_text())["plant"]
    assert plant == json.loads(json.dumps(numbers_of_loop(settings).plant))
    assert plant["input_delay_steps"] == 5 and plant["coefficients"]["omega_gravity"] == 208.3 * 1.05
