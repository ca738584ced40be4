"""The robot in 3D enters a run through ``fxts_launch.frames``; its transforms decode as ROS 2's own.

tf2_msgs is not among the PyPI wheels: the workspace builds its TFMessage from upstream's definition.
The bag's transforms must decode with rosbags' copy of ROS 2 Jazzy's types (written independently of
ours) exactly as with Foxglove's reader (mcap_ros2, which decodes with the schema the bag carries), and
that schema must be the same type as rosbags' TFMessage.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from fxts_analysis import scenarios
from fxts_bringup import launcher
from fxts_bringup.run_options import Options
from segway_sim.frames import Geometry, transforms, urdf

SCENARIO = "fxts_launch: {base: paper1, frames: true, name: framed1}\n"
TF, DESCRIPTION, STATE = "/tf", "/robot_description", "/segway/state"


def _ns(stamp: object) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec  # type: ignore[attr-defined]


def _flat(transform) -> tuple:  # noqa: ANN001
    tr, q = transform.transform.translation, transform.transform.rotation
    return (transform.header.frame_id, transform.child_frame_id, _ns(transform.header.stamp),
            tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w)


def test_a_scenario_asks_for_the_frames_and_they_follow_the_sensor_s_wheel(tmp_path: Path) -> None:
    path = tmp_path / "framed1.yaml"
    path.write_text(SCENARIO)
    assert "segway_frames" in scenarios.load(str(path)).graph
    assert "segway_frames" not in scenarios.load("paper1").graph
    real = scenarios.load("realistic1")
    assert "segway_frames" in real.graph and "fxts_estimator" in real.graph
    path.write_text("fxts_launch: {base: paper1, frames: true, estimator: true}\n"
                    "segway_sensor: {ros__parameters: {wheel_radius_m: 0.21}}\n")
    assert scenarios.load(str(path)).params["segway_frames"]["wheel_radius_m"] == 0.21
    path.write_text("fxts_launch: {base: paper1, frames: 1}\n")
    with pytest.raises(scenarios.ScenarioError, match="fxts_launch.frames in .* must be true or false, got 1"):
        scenarios.load(str(path))
    path.write_text("fxts_launch: {base: paper1}\nsegway_frames: {ros__parameters: {rate_hz: 2000.0}}\n")
    with pytest.raises(scenarios.ScenarioError, match="rate_hz"):  # a section of theirs adds them, and is checked
        scenarios.load(str(path))


def test_the_bag_s_transforms_decode_as_ros2_s_and_follow_the_recorded_state(tmp_path: Path) -> None:
    scenario = tmp_path / "framed1.yaml"
    scenario.write_text(SCENARIO)
    opts = Options(scenario=str(scenario), out=tmp_path / "run", overrides=[], duration_s=0.2, plots=False, quiet=True)
    assert launcher.run(opts) == 0
    bag = tmp_path / "run" / "run.mcap"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    # The summary's loss check covers the frames' topics: their final counts against the bag.
    assert "/segway_frames" in summary["nodes_final_diagnostics"]
    assert summary["messages_published"][TF] == summary["messages_recorded"][TF] == 11
    assert summary["messages_published"][DESCRIPTION] == 1 and summary["messages_missing"] == {}
    states: dict[int, tuple[float, float]] = {}
    ours: list[list[tuple]] = []
    descriptions: list[str] = []
    for m in read_ros2_messages(str(bag), topics=[STATE, TF, DESCRIPTION]):  # Foxglove's reader
        if m.channel.topic == STATE:
            states[_ns(m.ros_msg.header.stamp)] = (m.ros_msg.p, m.ros_msg.theta)
        elif m.channel.topic == TF:
            ours.append([_flat(t) for t in m.ros_msg.transforms])
        else:
            descriptions.append(m.ros_msg.data)
    assert descriptions == [urdf()]
    # 50 per simulated second, t = 0 included, each from the state of its instant.
    assert [tf[0][2] for tf in ours] == [k * 20_000_000 for k in range(11)]
    for tf in ours:
        t_ns = tf[0][2]
        expected = [(t.parent, t.child, t_ns, *t.translation, *t.rotation) for t in transforms(*states[t_ns], Geometry())]
        assert tf == expected

    store = get_typestore(Stores.ROS2_JAZZY)  # rosbags' own definition of ROS 2 Jazzy's types
    theirs = []
    with bag.open("rb") as f:
        reader = make_reader(f)
        for _schema, _channel, message in reader.iter_messages(topics=[TF]):
            theirs.append([_flat(t) for t in store.deserialize_cdr(message.data, "tf2_msgs/msg/TFMessage").transforms])
        summary = reader.get_summary()
        (schema,) = [summary.schemas[c.schema_id] for c in summary.channels.values() if c.topic == TF]
    assert theirs == ours
    assert schema.name == "tf2_msgs/msg/TFMessage" and schema.encoding == "ros2msg"
    main = schema.data.decode().split("=" * 80)[0]
    carried = get_types_from_msg(main, "tf2_msgs/msg/TFMessage")["tf2_msgs/msg/TFMessage"]
    assert carried == store.fielddefs["tf2_msgs/msg/TFMessage"]


UPSTREAM_TF_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
"""tf2_msgs/msg/TFMessage's type hash as ROS 2 Jazzy's own tf2_msgs reports it (``ros2 topic info -v
/tf`` of a robot_state_publisher): DDS endpoints carry it, and ROS 2 tools compare it."""


def test_the_built_tfmessage_has_ros_2_s_own_type_hash() -> None:
    from fxts_ros.workspace import ament_prefixes

    (description,) = [p / "share" / "tf2_msgs" / "msg" / "TFMessage.json" for p in ament_prefixes()
                      if (p / "share" / "tf2_msgs" / "msg" / "TFMessage.json").is_file()][:1]
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(description.read_text())["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == UPSTREAM_TF_HASH
