"""``launch.py node``: our controller alone, remapped onto another plant's topics, answers it.

The "other robot" is a scripted plant in another process with topic names of its own
(/other/odom, /other/cmd, /other/plan, /other/status); the controller joins its domain through
``launch.py node fxts_controller --ros-args -r ...`` and answers every state with a QP solution.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess

import pytest

from conftest import HERE, LAUNCH, PY

SOLVED = 0
REMAPS = ["-r", "segway/state:=/other/odom", "-r", "segway/voltage:=/other/cmd",
          "-r", "fxts/reference:=/other/plan", "-r", "fxts/controller_status:=/other/status"]


def test_the_controller_alone_remapped_answers_another_plant(procs, domain_id, tmp_path) -> None:
    ctl = procs.start([PY, LAUNCH, "node", "fxts_controller", "--domain-id", domain_id, "--ros-args", *REMAPS,
                       "-p", "lockstep:=false"], domain_id=domain_id)
    out = tmp_path / "answers.json"
    plant = procs.start([PY, HERE / "remapped_plant.py", "--out", out, "--steps", "20"], domain_id=domain_id)
    _stdout, stderr = plant.communicate(timeout=120)
    assert plant.returncode == 0, stderr
    r = json.loads(out.read_text())
    assert [c["step"] for c in r["cmds"]] == list(range(1, 21))
    assert all(math.isfinite(c["u"]) and abs(c["u"]) <= 25.0 and c["u_m"] == 0.5 for c in r["cmds"]), r["cmds"]
    assert any(c["u"] != c["u_m"] for c in r["cmds"])  # the barrier QP acts, not only the feed-forward
    assert {s["qp_status"] for s in r["statuses"]} == {SOLVED}
    ctl.send_signal(signal.SIGINT)
    stdout, stderr = ctl.communicate(timeout=30)
    assert ctl.returncode == 0, stdout + stderr
    assert f"fxts_controller on ROS domain {domain_id}" in stdout, stdout
    assert "configures and activates itself; its start gate waits for no reader, then answers the newest state" \
        in stdout, stdout


@pytest.mark.parametrize(("args", "text"), [
    (["fxts_controller", "--ros-args", "-p", "mdoe:=fxt"],
     "launch.py node: unknown parameter fxts_controller.mdoe in -p mdoe:=fxt (did you mean 'mode'?)"),
    (["segway_sim", "--ros-args", "-p", "dt:=fast"], "launch.py node: segway_sim.dt must be a number, got 'fast'"),
    (["fxts_planner", "--ros-args", "-p", "c:=.nan"], "launch.py node: fxts_planner.c must be finite, got nan"),
    (["fxts_recorder", "--ros-args", "-p", "chunk_sise:=1024"],
     "launch.py node: unknown parameter fxts_recorder.chunk_sise in -p chunk_sise:=1024 (did you mean 'chunk_size'?)"),
    (["segway_frames", "--ros-args", "-p", "rate_hs:=10.0"],  # the nodes a scenario adds start alone too
     "launch.py node: unknown parameter segway_frames.rate_hs in -p rate_hs:=10.0 (did you mean 'rate_hz'?)"),
    (["segway_sensor", "--ros-args", "-p", "gyro_std:=.inf"], "launch.py node: segway_sensor.gyro_std must be finite"),
    # A value the node itself would refuse is refused before it starts, in the node's words.
    (["segway_frames", "--ros-args", "-p", "rate_hz:=5000.0"],
     "launch.py node: segway_frames.rate_hz must be between 1 and 1000 (got 5000.0)"),
    (["fxts_controller", "--ros-args", "-p", "c:=-1.0"], "launch.py node: fxts_controller.c must be finite and > 0"),
])
def test_a_misspelt_or_mistyped_parameter_is_refused_before_the_node_starts(args, text) -> None:
    cp = subprocess.run([PY, LAUNCH, "node", *args], capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2, (cp.stdout, cp.stderr)
    assert cp.stderr.startswith(text) and len(cp.stderr.splitlines()) == 1, cp.stderr
    assert cp.stdout == ""  # nothing started


def test_a_params_file_is_checked_the_same_way(tmp_path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("fxts_controller:\n  ros__parameters:\n    w_detla: 1e-2\n")
    cp = subprocess.run([PY, LAUNCH, "node", "fxts_controller", "--ros-args", "--params-file", f],
                        capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2 and "unknown parameter fxts_controller.w_detla" in cp.stderr, cp.stderr
    assert "did you mean 'w_delta'" in cp.stderr


def test_what_a_node_waits_for_is_said() -> None:
    from fxts_bringup.node_args import waits_for

    assert waits_for("fxts_controller", {}, manual=True).startswith(
        "waits unconfigured for a lifecycle manager (e.g. `ros2 lifecycle set /fxts_controller configure`")
    assert "its start gate waits for 2 subscriber(s) of segway/voltage and 1 of fxts/controller_status (up to 30 s)" \
        in waits_for("fxts_controller", {"expected_subscribers": [2, 1]}, manual=False)
    plant = waits_for("segway_sim", {"expected_subscribers": 3, "expected_readers": ["fxts_controller"]},
                      manual=False, namespace="/r1")
    assert "its start gate waits for 3 subscriber(s) of segway/state among them fxts_controller" in plant, plant
    assert waits_for("fxts_recorder", {}, manual=False).startswith("records from its start")
    assert waits_for("fxts_estimator", {}, manual=False).startswith("answers what it reads from its start")
