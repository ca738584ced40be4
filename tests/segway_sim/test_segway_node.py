"""The segway_sim node as a process: lockstep determinism, saturation, rejected commands, timeouts,
configuration errors and realtime pacing (each test on its own ROS domain)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from segway_sim.integrator import simulate
from segway_sim.settings import PlantSettings

from fxts_ros.workspace import node_executable

CONTROLLER = Path(__file__).with_name("scripted_controller.py")
PLANT = node_executable("segway_sim")  # colcon console_script, on the venv or the docker prefix
X0 = PlantSettings.x0
DT = 1e-4
STEPS = 500  # duration_s = 0.05 at dt = 1e-4


PLANT_TIMEOUT_S = 300.0
"""Bounds only a plant that hangs: a loaded machine ran 6 lockstep steps a second (500 in 80 s)."""
CONTROLLER_AFTER_PLANT_S = 60.0
"""The scripted controller ends on the plant's own events (its final status, its leaving the
graph) and then only takes what is queued; still running this long after the plant, it hung."""


def _run(processes, out: Path, *, profile: str, last: int, params: list[str]):
    """Start the scripted controller, then the plant; return (controller record, plant output)."""
    ctl = processes.start(sys.executable, CONTROLLER, "--out", out, "--profile", profile, "--last", str(last))
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", *(a for p in params for a in ("-p", p)))
    plant_out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    try:
        ctl_out, _ = ctl.communicate(timeout=CONTROLLER_AFTER_PLANT_S)
    except subprocess.TimeoutExpired:
        ctl.kill()
        ctl_out, _ = ctl.communicate()
        msg = (f"the scripted controller was still running {CONTROLLER_AFTER_PLANT_S:g} s after the plant exited "
               f"with {plant.returncode}:\n{plant_out}\ncontroller:\n{ctl_out}")
        raise AssertionError(msg) from None
    assert plant.returncode == 0, plant_out
    assert ctl.returncode == 0, f"{ctl_out}\nplant:\n{plant_out}"
    return json.loads(out.read_text()), plant_out


def _lockstep(processes, out: Path, profile: str, *extra: str):
    # The controller answers every state, the last (STEPS) included: the plant waits for it.
    params = ["duration_s:=0.05", "expected_subscribers:=1", "command_timeout_s:=10.0", *extra]
    return _run(processes, out, profile=profile, last=STEPS + 1, params=params)


def _valid_inputs(sent: list[list[object]], steps: int) -> list[float]:
    """The protocol's oracle: the first finite command for step k sent in answer to state k.

    Every state 0..steps was answered; the commands of 0..steps-1 are the applied inputs (the
    last state's is checked, never applied)."""
    valid: dict[int, float] = {}
    for state_k, step, u_hex in sent:
        u = float.fromhex(u_hex)
        if state_k == step and math.isfinite(u) and step not in valid:
            valid[step] = u
    assert sorted(valid) == list(range(steps + 1))
    return [valid[k] for k in range(steps)]


def _assert_matches_offline(record: dict, inputs: list[float], u_max: float, delay: int = 0) -> np.ndarray:
    """Received states are exactly simulate() with the clipped inputs (``delay`` steps late, 0 V before);
    returns the clipped inputs as applied."""
    applied = np.clip([0.0] * delay + list(inputs[: len(inputs) - delay]), -u_max, u_max)
    expected = simulate(X0, applied, DT)
    states = record["states"]
    assert [s[0] for s in states] == list(range(len(inputs) + 1))
    for k, (_, *fields) in enumerate(states):
        u_prev = applied[k - 1] if k else 0.0
        assert fields == [float(v).hex() for v in (*expected[k], u_prev)], f"state {k} differs"
    return applied


def _counter(record: dict, key: str) -> int:
    return int(record["diagnostics"][key])


def test_lockstep_runs_are_bit_identical_and_equal_offline_simulation(processes, tmp_path: Path) -> None:
    first, plant_out = _lockstep(processes, tmp_path / "run1.json", "sine")
    second, _ = _lockstep(processes, tmp_path / "run2.json", "sine")
    assert len(first["states"]) == STEPS + 1
    assert first["states"] == second["states"]
    assert "finished after 500 steps" in plant_out

    inputs = _valid_inputs(first["sent"], STEPS)
    assert inputs == [20.0 * math.sin(k / 37.0) + 30.0 * (k % 50 == 0) for k in range(STEPS)]
    _assert_matches_offline(first, inputs, u_max=25.0)

    saturated = sum(abs(u) > 25.0 for u in inputs)
    assert saturated > 0
    for record in (first, second):
        assert _counter(record, "steps") == STEPS
        assert _counter(record, "saturated") == saturated
        assert _counter(record, "rejected_nonfinite") == _counter(record, "rejected_wrong_step") == 0
        assert record["diagnostics"]["published:/segway/state"] == str(STEPS + 1)


def test_an_input_delay_applies_each_command_d_steps_late_and_reports_it_as_applied(processes, tmp_path: Path) -> None:
    delay = 7
    record, _ = _lockstep(processes, tmp_path / "delayed.json", "sine", f"input_delay_s:={delay * DT}")
    inputs = _valid_inputs(record["sent"], STEPS)
    applied = _assert_matches_offline(record, inputs, u_max=25.0, delay=delay)
    u_applied = [float.fromhex(s[5]) for s in record["states"][1:]]
    assert u_applied[:delay] == [0.0] * delay
    assert u_applied[delay:] == list(np.clip(inputs[: STEPS - delay], -25.0, 25.0)) == list(applied[delay:])
    # Saturation is counted on what is applied: the delayed commands of the run.
    assert _counter(record, "saturated") == sum(abs(u) > 25.0 for u in inputs[: STEPS - delay])


def test_commands_beyond_u_max_are_applied_saturated_and_counted(processes, tmp_path: Path) -> None:
    u_max = 30.0
    record, _ = _lockstep(processes, tmp_path / "big.json", "big", f"u_max:={u_max}")
    inputs = _valid_inputs(record["sent"], STEPS)
    applied = _assert_matches_offline(record, inputs, u_max=u_max)

    beyond = [k for k, u in enumerate(inputs) if abs(u) > u_max]
    assert len(beyond) > 50
    u_applied = [float.fromhex(s[5]) for s in record["states"][1:]]
    assert max(abs(u) for u in u_applied) == u_max
    for k in beyond:
        assert u_applied[k] == math.copysign(u_max, inputs[k]) == applied[k]
    assert _counter(record, "saturated") == len(beyond)


def test_invalid_commands_are_rejected_counted_and_never_integrated(processes, tmp_path: Path) -> None:
    record, _ = _lockstep(processes, tmp_path / "faulty.json", "faulty")
    sent = record["sent"]
    inputs = _valid_inputs(sent, STEPS)
    _assert_matches_offline(record, inputs, u_max=25.0)

    nonfinite = sum(not math.isfinite(float.fromhex(u)) for _, _, u in sent)
    wrong_step = len(sent) - nonfinite - (STEPS + 1)  # one valid command per state 0..STEPS
    assert nonfinite > 50 and wrong_step > 150  # every kind occurred many times
    assert {s[1] - s[0] for s in sent} == {-1, 0, 1}  # stale, this step, a future step
    assert _counter(record, "rejected_nonfinite") == nonfinite
    assert _counter(record, "rejected_wrong_step") == wrong_step
    assert _counter(record, "steps") == STEPS
    assert record["diagnostics"]["finished"] == "1"
    assert record["diagnostics"]["_message"] == "rejected commands (see counters)"


def test_lockstep_without_controller_fails_clearly_within_the_command_timeout(processes) -> None:
    timeout_s = 1.0
    # The first command waits for the larger of the two timeouts (the graph is still connecting).
    # The wait is timed between two lines the node itself logs: rcl's debug line for its first
    # wait set (the node is built, no subscriber is expected, so the wait starts at once) and the
    # error. The process start (rclpy import: 0.5 s, 5 s on a loaded machine) is not counted.
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", "-p", f"command_timeout_s:={timeout_s}",
                            "-p", f"start_timeout_s:={timeout_s}", "--log-level", "rcl:=debug")
    out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    assert plant.returncode not in (0, None), out
    assert "no valid command for step 0 within 1.0 s" in out
    assert "Traceback" not in out
    waits = re.findall(r"^\[DEBUG\] \[([\d.]+)\] \[rcl\]: Initializing wait set", out, re.M)
    errors = re.findall(r"^\[ERROR\] \[([\d.]+)\]", out, re.M)
    assert waits and len(errors) == 1, out
    elapsed = float(errors[0]) - float(waits[0])
    # At least the timeout (less the microseconds between the first wait set and the deadline);
    # the upper bound only tells it from the 10 s default, with room for a loaded machine.
    assert timeout_s - 0.01 <= elapsed < 9.0, elapsed


@pytest.mark.parametrize(
    ("param", "value"),
    [("dt", "-1.0"), ("dt", "abc"), ("dt", ".nan"), ("u_max", "-5.0"), ("mode", "fast"), ("duration_s", "0.00015"),
     ("x0", "[0.0, 0.0]"), ("input_delay_s", "0.00015"), ("input_delay_s", "-0.0001"), ("input_delay_s", ".nan"),
     ("mismatch_gravity", "0.0"), ("disturbance", "wind")],
)
def test_configuration_error_exits_2_with_one_line_naming_the_parameter(processes, param: str, value: str) -> None:
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", "-p", f"{param}:={value}")
    out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    lines = [line for line in out.splitlines() if line.strip()]
    assert plant.returncode == 2, out
    assert len(lines) == 1, out
    assert "configuration error" in lines[0]
    assert f"segway_sim.{param}" in lines[0]
    assert "Traceback" not in out


def test_realtime_mode_follows_the_wall_clock(processes, tmp_path: Path) -> None:
    dt, duration_s = 1e-3, 1.0
    nominal = round(duration_s / dt)
    params = ["mode:=realtime", f"dt:={dt}", f"duration_s:={duration_s}", "expected_subscribers:=1"]
    record, plant_out = _run(processes, tmp_path / "rt.json", profile="sine", last=0, params=params)
    diag = record["diagnostics"]
    assert diag["finished"] == "1"
    # The plant's own report (wall time from state 0 to the end): it never runs ahead of the wall
    # clock, so one simulated second takes at least one wall second. An unpaced plant takes ~0.1 s.
    wall_s = float(diag["wall_s"])
    assert wall_s >= duration_s, wall_s
    assert float(diag["steps_per_wall_s"]) <= (1 + 1e-6) / dt
    assert f"finished after {nominal} steps" in plant_out

    steps = [s[0] for s in record["states"]]
    assert len(steps) >= 0.3 * nominal, plant_out
    assert steps == sorted(set(steps)) and steps[-1] == nominal
    # The lag reported is the last step's, taken before the final report: not more than the time
    # the run took beyond its duration.
    lag_s = float(diag["lag_s"])
    assert 0.0 <= lag_s <= wall_s - duration_s + 1e-5, (lag_s, wall_s)
    # Zero-order hold of the latest valid command: every applied voltage is one that was sent.
    sent = {float.fromhex(u) for _, _, u in record["sent"]} | {0.0}
    sent_clipped = {float(np.clip(u, -25.0, 25.0)) for u in sent}
    assert {float.fromhex(s[5]) for s in record["states"]} <= sent_clipped


def test_realtime_mode_that_cannot_keep_up_reports_its_lag(processes, tmp_path: Path) -> None:
    """At dt = 1 us (a million steps per second) no Python plant keeps up: it runs as fast as it
    can, always late, and the lag it reports for its last step is the time it ran beyond its
    duration (less the final report's own microseconds)."""
    dt, duration_s = 1e-6, 0.01
    params = ["mode:=realtime", f"dt:={dt}", f"duration_s:={duration_s}", "expected_subscribers:=1"]
    record, plant_out = _run(processes, tmp_path / "late.json", profile="silent", last=0, params=params)
    diag = record["diagnostics"]
    assert diag["finished"] == "1" and "finished after 10000 steps" in plant_out
    wall_s, lag_s = float(diag["wall_s"]), float(diag["lag_s"])
    assert wall_s > 5 * duration_s, wall_s  # it could not keep up
    behind = wall_s - duration_s
    assert 0.9 * behind - 0.05 <= lag_s <= behind + 1e-5, (lag_s, wall_s)


def test_plant_starts_only_when_expected_subscribers_match(processes, tmp_path: Path) -> None:
    # No subscriber: the start timeout expires before step 0 and the plant exits non-zero.
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", "-p", "expected_subscribers:=1", "-p", "start_timeout_s:=0.5")
    try:
        out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail("plant did not give up waiting for subscribers")
    assert plant.returncode == 1, out
    assert "only 0 of 1 expected subscribers" in out


def test_named_readers_are_waited_for_and_an_outsider_does_not_stand_in(processes, tmp_path: Path) -> None:
    # One subscription matches (the scripted controller), but it is not the node the plant names.
    ctl = processes.start(sys.executable, CONTROLLER, "--out", tmp_path / "unused.json", "--timeout", "15")
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", "-p", "expected_subscribers:=1",
                            "-p", "expected_readers:=[fxts_planner]", "-p", "start_timeout_s:=2.0")
    out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    ctl.kill()
    assert plant.returncode == 1, out
    assert "not subscribed: fxts_planner" in out
    # Named correctly (by plain name and by full name), the same reader lets the plant start.
    record, _ = _lockstep(processes, tmp_path / "named.json", "sine",
                          "expected_readers:=[scripted_controller, /scripted_controller]")
    assert [s[0] for s in record["states"]] == list(range(STEPS + 1))


def test_lockstep_waits_for_the_answer_to_the_last_state(processes, tmp_path: Path) -> None:
    # A controller that stops answering before the last state: the run does not end as finished.
    ctl = processes.start(sys.executable, CONTROLLER, "--out", tmp_path / "short.json", "--last", str(STEPS),
                          "--timeout", "20")
    plant = processes.start(PLANT, "--ros-args", "-p", "autostart:=true", "-p", "duration_s:=0.05", "-p", "expected_subscribers:=1",
                            "-p", "command_timeout_s:=1.0")
    out, _ = plant.communicate(timeout=PLANT_TIMEOUT_S)
    ctl.kill()
    assert plant.returncode == 1, out
    assert f"no valid command for step {STEPS} within 1.0 s" in out
