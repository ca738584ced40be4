"""The sensor and the estimator in the graph: a scenario asks for them, the controller and the planner read the estimate.

A 0.2 s run of scenario 1 with ``fxts_launch.estimator: true`` and a noisy sensor, composed in one
process and with every node in its own:
the bag holds one Imu, one JointState and one covariance per sensor period, one estimate per step, and
the estimates and commands are those of the ROS-free loop with the estimator in it
(:func:`fxts_analysis.estimated_loop.run_estimated_loop`), number for number: the controller answered
the estimate of every step, and the message path computes what the single-process reference does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from fxts_analysis.estimated_loop import run_estimated_loop
from fxts_analysis.sweep import loop_settings
from fxts_bringup import launcher
from fxts_bringup.run_options import Options
from fxts_estimator.ekf import EkfSettings
from segway_sim.sensor import SensorSettings

NOISE = {"seed": 5, "encoder_position_std": 1e-3, "encoder_velocity_std": 1e-3, "gyro_std": 1e-3}
SCENARIO = f"""
fxts_launch: {{base: paper1, estimator: true, name: estimated1}}
segway_sensor:
  ros__parameters: {NOISE}
"""
TOPICS = ["/segway/state", "/segway/imu", "/segway/joint_states", "/segway/state_estimate",
          "/segway/boundary_state_estimate", "/segway/state_estimate_covariance", "/segway/voltage"]


@pytest.mark.parametrize("isolated", [False, True], ids=["composed", "isolated"])
def test_the_controller_answers_the_estimate_of_every_step(tmp_path: Path, isolated: bool) -> None:
    scenario = tmp_path / "estimated1.yaml"
    scenario.write_text(SCENARIO)
    opts = Options(scenario=str(scenario), out=tmp_path / "run", overrides=[], duration_s=0.2, plots=False,
                   quiet=True, isolated=isolated)
    assert launcher.run(opts) == 0
    got: dict[str, list[object]] = {t: [] for t in TOPICS}
    for m in read_ros2_messages(str(tmp_path / "run" / "run.mcap"), topics=TOPICS):
        got[m.channel.topic].append(m.ros_msg)
    counts = {t: len(v) for t, v in got.items()}
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    # The summary's loss check covers the sensor's and the estimator's topics too.
    assert {"/segway_sensor", "/fxts_estimator"} <= set(summary["nodes_final_diagnostics"])
    assert {t: summary["messages_published"][t] for t in TOPICS} == counts and summary["messages_missing"] == {}
    assert counts == {"/segway/state": 2001, "/segway/imu": 201, "/segway/joint_states": 201,
                      "/segway/state_estimate": 2001, "/segway/boundary_state_estimate": 2,
                      "/segway/state_estimate_covariance": 201, "/segway/voltage": 2001}
    est = got["/segway/state_estimate"]
    assert [e.step for e in est] == list(range(2001))  # type: ignore[attr-defined]
    assert [c.step for c in got["/segway/voltage"]] == list(range(2001))  # type: ignore[attr-defined]
    xhat = np.array([[e.p, e.v, e.theta, e.omega] for e in est])  # type: ignore[attr-defined]
    x = np.array([[s.p, s.v, s.theta, s.omega] for s in got["/segway/state"]])  # type: ignore[attr-defined]
    u = np.array([c.u for c in got["/segway/voltage"]])  # type: ignore[attr-defined]
    assert not np.array_equal(xhat, x)  # the controller did not get the true state
    sensor = SensorSettings(**NOISE)  # type: ignore[arg-type]
    ls = loop_settings("paper1", duration_s=0.2)
    ref = run_estimated_loop(ls, sensor, EkfSettings(x0=tuple(ls.plant.x0)))
    np.testing.assert_array_equal(x, ref.x)
    np.testing.assert_array_equal(xhat, ref.xhat)
    np.testing.assert_array_equal(np.clip(u[:-1], -25.0, 25.0), ref.u)
    cov = np.array([c.covariance for c in got["/segway/state_estimate_covariance"]]).reshape(-1, 4, 4)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(cov, ref.p[ref.measured])
