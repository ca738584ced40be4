"""The sensor enters the graph through its table entry: composed, it reads every sensor period of the plant.

The bag then holds one Imu and one JointState per millisecond (the default 1 kHz), stamped with the
state they read, whose values are the sensor model's reading of the recorded true state (the default
sensor is ideal, so exactly ``H x``), while the controller still answers every state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from fxts_bringup import launcher
from fxts_bringup.run_options import Options
from fxts_ros.graph import GRAPH, SENSOR
from segway_sim.sensor import measurement_matrix


def _ns(stamp: object) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec  # type: ignore[attr-defined]


@pytest.mark.parametrize("isolated", [False], ids=["composed"])
def test_the_sensor_publishes_one_reading_per_period_of_the_true_state(tmp_path: Path, isolated: bool) -> None:
    graph = GRAPH.with_role(SENSOR, after="segway_sim")
    assert graph.names.index("segway_sensor") == graph.names.index("segway_sim") + 1 and "segway_sensor" not in GRAPH
    opts = Options(scenario="paper1", out=tmp_path, overrides=[], duration_s=0.2, plots=False, quiet=True,
                   isolated=isolated, graph=graph)
    assert launcher.run(opts) == 0
    states: dict[int, tuple[float, ...]] = {}
    imu: list[tuple[int, float]] = []
    joints: list[tuple[int, list[float], list[float], list[str]]] = []
    statuses = 0
    topics = ["/segway/state", "/segway/imu", "/segway/joint_states", "/fxts/controller_status"]
    for m in read_ros2_messages(str(tmp_path / "run.mcap"), topics=topics):
        msg, topic = m.ros_msg, m.channel.topic
        if topic == "/segway/state":
            states[_ns(msg.header.stamp)] = (msg.p, msg.v, msg.theta, msg.omega)
        elif topic == "/segway/imu":
            imu.append((_ns(msg.header.stamp), msg.angular_velocity.y))
            assert msg.orientation_covariance[0] == -1.0 and msg.header.frame_id == "base_link"
        elif topic == "/segway/joint_states":
            joints.append((_ns(msg.header.stamp), list(msg.position), list(msg.velocity), list(msg.name)))
        else:
            statuses += 1
    assert statuses == 2001  # every state of 0.2 s at 10 kHz answered, as without the sensor
    assert [t for t, _ in imu] == [k * 1_000_000 for k in range(201)]  # one per millisecond, t = 0 included
    assert [t for t, *_ in joints] == [t for t, _ in imu]
    h = measurement_matrix(wheel_radius_m=0.195, measure_pitch=False)
    for (t, rate), (_, pos, vel, names) in zip(imu, joints, strict=True):
        y = h @ np.array(states[t])
        assert names == ["left_wheel_joint", "right_wheel_joint"]
        assert pos == pytest.approx(list(y[:2]), abs=1e-12) and vel == pytest.approx(list(y[2:4]), abs=1e-12)
        assert rate == pytest.approx(y[4], abs=1e-12)
