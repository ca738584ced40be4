"""The live view: the Foxglove WebSocket server the recorder runs with ``launch.py run --foxglove``.

A real client (``foxglove_client``, the protocol the Foxglove app speaks) connects to the bridge
alone and to live runs of the graph, composed and one process per node, and decodes what it gets;
the shipped layout names only fields our messages have.
"""

from __future__ import annotations

import json
import math
import re
import socket
import subprocess
import time
from pathlib import Path

import pytest
from conftest import LAUNCH, PY, ROOT
from foxglove_client import LiveClient
from diagnostic_msgs.msg import DiagnosticArray
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from std_msgs.msg import Header, String

from fxts_bag import msgdefs
from fxts_analysis import scenarios
from fxts_bag.foxglove_bridge import BURST, BridgeError, FoxgloveBridge, check_port, parse_port
from fxts_ros.cdr import serializer
from fxts_ros.diagnostic_keys import FINAL

STATE = "/segway/state"
STATE_TYPE = "fxts_msgs/msg/SegwayState"
DIAGNOSTICS = "/diagnostics"
LAYOUT = ROOT / "docs" / "foxglove" / "fxts_layout.json"
TYPES = {STATE: SegwayState, "/fxts/controller_status": ControllerStatus, "/fxts/reference": PlannerReference}


def _state(step: int) -> bytes:
    return serializer(SegwayState)(SegwayState(header=Header(frame_id="map"), step=step, p=0.1 * step))


def _wait_for(client: LiveClient, topic: str, timeout_s: float = 60.0) -> dict:
    for _event in client.events(timeout_s):
        if topic in client.channels:
            break
    assert topic in client.channels, f"{topic} never advertised: {sorted(client.channels)}"
    return client.channels[topic]


def _received(client: LiveClient, n: int, timeout_s: float = 5.0) -> list[tuple[str, int, bytes]]:
    """The next ``n`` messages (fewer if the server sends no more within ``timeout_s``)."""
    frames: list[tuple[str, int, bytes]] = []
    for event in client.events(timeout_s):
        if event is not None:
            frames.append(event)
            if len(frames) == n:
                break
    return frames


def test_the_bridge_serves_ros2msg_schemas_and_cdr_at_most_max_hz_per_topic() -> None:
    bridge = FoxgloveBridge(port=0, max_hz=10.0)
    try:
        bridge.advertise(STATE, STATE_TYPE)  # before its first message
        with LiveClient(bridge.url, wait_s=5) as client:
            assert client.server_info["op"] == "serverInfo"
            channel = _wait_for(client, STATE, 5)
            assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == (
                "cdr", STATE_TYPE, "ros2msg")
            assert channel["schema"] == msgdefs.schema_text(STATE_TYPE)  # the bag's schema text, byte for byte
            client.subscribe(STATE)
            # The server does not acknowledge a subscription: offer messages (log) seconds apart
            # until one arrives.
            t_ns = 0
            while not [e for e in client.events(0.2) if e is not None]:
                t_ns += 1_000_000_000
                assert t_ns < 50e9, "no message after subscribing"
                bridge.offer(STATE, STATE_TYPE, _state(0), t_ns)
            # A burst after a quiet second passes whole (every node's /diagnostics comes together).
            start = t_ns + 10_000_000_000
            for k in range(BURST):
                bridge.offer(STATE, STATE_TYPE, _state(k), start)
            burst = _received(client, BURST)
            assert [deserialize_message(p, SegwayState).step for _t, _l, p in burst] == list(range(BURST))
            assert {log_time for _t, log_time, _p in burst} == {start}
            # Then ten seconds of a 1 kHz stream: held to 10 per second, evenly once the bucket is
            # empty, each message's bytes and log time as offered.
            for k in range(1, 10_001):
                bridge.offer(STATE, STATE_TYPE, _state(k), start + k * 1_000_000)
            frames = _received(client, 200, timeout_s=2.0)
            assert 100 <= len(frames) <= 101, len(frames)
            steps = [deserialize_message(p, SegwayState).step for _t, _l, p in frames]
            assert [log_time for _t, log_time, _p in frames] == [start + k * 1_000_000 for k in steps]
            assert all(b - a == 100 for a, b in zip(steps[1:], steps[2:])), steps[:5]
    finally:
        bridge.close()


def test_a_client_that_stops_reading_holds_up_neither_the_publisher_nor_the_end() -> None:
    bridge = FoxgloveBridge(port=0, max_hz=0)  # no decimation: every message goes to the client's queue
    try:
        bridge.advertise(STATE, STATE_TYPE)
        with LiveClient(bridge.url, wait_s=5) as client:
            _wait_for(client, STATE, 5)
            client.subscribe(STATE)
            time.sleep(0.3)
            data = _state(1)
            n = 300_000  # thirty seconds of 10 kHz into a client that reads none of it
            t0 = time.perf_counter()
            for k in range(n):
                bridge.offer(STATE, STATE_TYPE, data, k)
            per_message_us = (time.perf_counter() - t0) / n * 1e6
            # The SDK's own stop waits about 50 s for such a client (measured); the run's end must not.
            t0 = time.monotonic()
            bridge.close()
            assert time.monotonic() - t0 < 3.0
        assert bridge.forwarded == n and bridge.errors == 0
        assert per_message_us < 20, per_message_us  # measured 0.4-1.3 us; blocking would be a hang
    finally:
        bridge.close()


def test_a_viewer_that_subscribes_late_gets_the_latest_of_a_latched_topic_only() -> None:
    latched, stream = "/robot_description", STATE
    bridge = FoxgloveBridge(port=0, max_hz=0, latched=[latched])
    try:
        string = serializer(String)
        bridge.offer(latched, "std_msgs/msg/String", string(String(data="old")), 1)
        bridge.offer(latched, "std_msgs/msg/String", string(String(data="urdf")), 2)
        bridge.offer(stream, STATE_TYPE, _state(7), 3)  # before anyone subscribed: gone for the viewer
        with LiveClient(bridge.url, wait_s=5) as client:
            _wait_for(client, latched, 5)
            _wait_for(client, stream, 5)
            client.subscribe(latched)
            client.subscribe(stream)
            got = [e for e in client.events(2.0) if e is not None]
        assert [(t, log_time, deserialize_message(p, String).data) for t, log_time, p in got] == [(latched, 2, "urdf")]
    finally:
        bridge.close()


@pytest.mark.parametrize("text", ["abc", "-1", "65536", "8765.5", ""])
def test_a_port_that_is_not_a_port_is_refused(text: str) -> None:
    with pytest.raises(BridgeError, match="--foxglove takes a TCP port"):
        parse_port(text)


def test_a_busy_port_is_refused_before_anything_starts(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(BridgeError, match="in use"):
            check_port(port)
        cp = subprocess.run([PY, LAUNCH, "run", "--scenario", "paper1", "--out", tmp_path / "x", "--foxglove", str(port)],
                            cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2, (cp.stdout, cp.stderr)
    assert cp.stderr.startswith(f"launch.py: --foxglove {port}: port in use") and len(cp.stderr.splitlines()) == 1
    assert not (tmp_path / "x").exists()
    cp = subprocess.run([PY, LAUNCH, "run", "--scenario", "paper1", "--out", tmp_path / "x", "--foxglove", "http"],
                        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2 and cp.stderr.startswith("launch.py: --foxglove takes") and len(cp.stderr.splitlines()) == 1


@pytest.mark.parametrize(("composition", "duration"), [((), "1.0"), (("--isolated",), "0.2")],
                         ids=["composed", "isolated"])
def test_a_live_run_serves_the_state_to_a_websocket_client(tmp_path: Path, composition: tuple, duration: str) -> None:
    """The URL printed at start, /segway/state advertised with the bag's schema, decoded messages
    with finite fields and increasing steps; every node's final /diagnostics (published together
    at the end) reaches the viewer; the bag still has every message."""
    out = tmp_path / "run"
    argv = [PY, LAUNCH, "run", "--scenario", "paper1", "--out", out, "--duration", duration, "--no-plots",
            "--foxglove", "0", *composition]
    proc = _start(argv)
    try:
        url = _live_url(proc)
        states = []
        with LiveClient(url, wait_s=10) as client:
            channel = _wait_for(client, STATE)
            assert channel["schema"] == msgdefs.schema_text(STATE_TYPE) and channel["encoding"] == "cdr"
            client.subscribe(STATE)
            client.subscribe(DIAGNOSTICS)  # advertised from the start, as every known topic
            finals_live = set()
            for event in client.events(120):
                if event is not None and event[0] == STATE:
                    states.append(deserialize_message(event[2], SegwayState))
                elif event is not None:
                    finals_live |= _finals(event[2])
            assert client.closed  # the run's end closes the live view
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stdout + stderr
    assert len(states) >= 5, len(states)
    assert all(math.isfinite(v) for s in states for v in (s.p, s.v, s.theta, s.omega, s.u_applied))
    steps = [s.step for s in states]
    assert steps == sorted(set(steps)) and steps[-1] > steps[0]
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["messages_missing"] and summary["messages_recorded"][STATE] == summary["steps"] + 1
    with open(out / "run.mcap", "rb") as f:
        finals_bag = set().union(*(_finals(m.data) for _s, _c, m in make_reader(f).iter_messages([DIAGNOSTICS])))
    assert len(finals_bag) >= 3 and finals_live == finals_bag, (finals_live, finals_bag)


def _start(argv: list) -> subprocess.Popen:
    return subprocess.Popen([str(a) for a in argv], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _live_url(proc: subprocess.Popen) -> str:
    """The live view's address, from the launcher's line that prints it."""
    lines = []
    while (line := proc.stdout.readline()) and "live view: ws://" not in line:
        lines.append(line)
    url = re.search(r"live view: (ws://127\.0\.0\.1:\d+) ", line)
    assert url, "".join(lines) + proc.stderr.read()
    return url.group(1)


def _finals(cdr: bytes) -> set[str]:
    """Names of the nodes whose final /diagnostics this message carries."""
    return {st.name for st in deserialize_message(cdr, DiagnosticArray).status if any(kv.key == FINAL for kv in st.values)}


def _series(config: dict) -> list[str]:
    paths = [p["value"] for p in config.get("paths", [])]
    return paths + ([config["xAxisPath"]["value"]] if "xAxisPath" in config else [])


def _leaves(node: object) -> list[str]:
    return [node] if isinstance(node, str) else [*_leaves(node["first"]), *_leaves(node["second"])]


def test_the_layout_plots_fields_our_messages_have_and_the_paper_bounds() -> None:
    layout = json.loads(LAYOUT.read_text())
    assert sorted(_leaves(layout["layout"])) == sorted(layout["configById"])
    plots = {k: v for k, v in layout["configById"].items() if k.startswith("Plot!")}
    for config in plots.values():
        for value in _series(config):
            if re.fullmatch(r"-?\d+(\.\d+)?", value):
                continue  # a reference line
            topic, field = value.rsplit(".", 1)
            assert field in TYPES[topic].get_fields_and_field_types(), value
    plane = plots["Plot!ptheta"]
    assert (plane["xAxisVal"], plane["xAxisPath"]["value"], _series(plane)[0]) == (
        "custom", f"{STATE}.p", f"{STATE}.theta")
    assert {"/fxts/controller_status.h", "/fxts/controller_status.u", "/fxts/controller_status.u_m"} <= {
        v for c in plots.values() for v in _series(c)}
    bounds = {float(v) for v in _series(plots["Plot!input"]) if re.fullmatch(r"-?\d+(\.\d+)?", v)}
    for name in ("paper1", "paper2"):  # the layout's bounds are the paper's (both scenarios)
        numbers = scenarios.load(name).numbers()
        assert bounds == {numbers.u_max, -numbers.u_max, numbers.um_max, -numbers.um_max}, name
    assert layout["configById"]["RawMessages!plan"]["topicPath"] in TYPES


def test_the_layout_s_3d_panel_follows_the_robot_s_frames_and_draws_its_urdf() -> None:
    from fxts_ros.graph import FRAMES
    from segway_sim.frames import transforms

    panel = json.loads(LAYOUT.read_text())["configById"]["3D!robot"]
    streams = {"/" + s.topic: s.type_name for s in FRAMES.publishes}
    assert streams == {"/tf": "tf2_msgs/msg/TFMessage", "/robot_description": "std_msgs/msg/String"}
    assert panel["followTf"] in {t.child for t in transforms(0.0, 0.0)}
    assert panel["topics"] == {"/robot_description": {"visible": True}}  # Foxglove's URDF topic, off by default
    assert panel["layers"]["grid"]["frameId"] == "world"


def test_a_live_run_with_the_frames_serves_transforms_and_the_urdf_as_ros2_types(tmp_path: Path) -> None:
    """What the live view serves of the robot in 3D decodes with rosbags' own ROS 2 Jazzy types: the
    transforms of world -> base_link -> the wheels, and the URDF (a late subscriber gets it too)."""
    from rosbags.typesys import Stores, get_typestore

    from segway_sim.frames import urdf

    scenario = tmp_path / "framed.yaml"
    scenario.write_text("fxts_launch: {base: paper1, frames: true, name: framed}\n")
    argv = [PY, LAUNCH, "run", "--scenario", scenario, "--out", tmp_path / "run", "--duration", "2.0", "--no-plots",
            "--foxglove", "0", "--foxglove-rate", "0"]
    store = get_typestore(Stores.ROS2_JAZZY)
    proc = _start(argv)
    try:
        url = _live_url(proc)
        got: dict[str, list] = {"/tf": [], "/robot_description": []}
        with LiveClient(url, wait_s=10) as client:
            for topic, type_name in (("/tf", "tf2_msgs/msg/TFMessage"), ("/robot_description", "std_msgs/msg/String")):
                channel = _wait_for(client, topic)
                assert (channel["schemaName"], channel["encoding"]) == (type_name, "cdr")
                assert channel["schema"] == msgdefs.schema_text(type_name)
                client.subscribe(topic)
            for event in client.events(120):
                if event is not None:
                    got[event[0]].append(store.deserialize_cdr(event[2], channel_types[event[0]]))
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stdout + stderr
    assert got["/tf"], "no transforms served"
    assert all([(t.header.frame_id, t.child_frame_id) for t in m.transforms] == [
        ("world", "base_link"), ("base_link", "left_wheel"), ("base_link", "right_wheel")] for m in got["/tf"])
    assert [m.data for m in got["/robot_description"]] == [urdf()]


channel_types = {"/tf": "tf2_msgs/msg/TFMessage", "/robot_description": "std_msgs/msg/String"}
