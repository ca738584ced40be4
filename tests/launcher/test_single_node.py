"""``launch.py node``: our controller alone, remapped onto another plant's topics, answers it.

The "other robot" is a scripted plant in another process with topic names of its own
(/other/odom, /other/cmd, /other/plan, /other/status); the controller joins its domain through
``launch.py node fxts_controller --ros-args -r ...`` and answers every state with a QP solution.
"""

from __future__ import annotations

import json
import math
import signal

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
    assert f"fxts_controller on ROS domain {domain_id}" in stdout and "active once configured" in stdout
