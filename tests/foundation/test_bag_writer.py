"""The bag writer (foxglove-sdk's MCAP writer in rosbag2's convention): what it writes reads back
field by field in rosbags and mcap_ros2, and a writer killed mid-chunk is repaired."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock

import fxts_msgs.msg as m
from fxts_bag import bagqos, msgdefs
from fxts_bag.bag_writer import BagWriter
from fxts_bag.repair import is_finalised, repair
from fxts_ros import qos
from fxts_ros.cdr import serializer

sys.path.insert(0, str(Path(__file__).parent))
from roundtrip_peer import filled  # noqa: E402

T0 = 1_700_000_000_000_000_000
N = 40  # messages per topic


def _messages() -> dict[str, tuple[str, list[object]]]:
    """``{topic: (type, messages)}``: every fxts type filled field by field, and the ROS types the
    graph records, each topic with its own values."""
    out: dict[str, tuple[str, list[object]]] = {}
    for name in ("SegwayState", "VoltageCommand", "PlannerReference", "ControllerStatus", "RecorderStatus"):
        out[f"/t/{name}"] = (f"fxts_msgs/msg/{name}", [filled(getattr(m, name), s) for s in range(N)])
    clocks = []
    for k in range(N):
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(k * 100_000 + 7, 1_000_000_000)
        clocks.append(c)
    out["/clock"] = ("rosgraph_msgs/msg/Clock", clocks)
    diags = []
    for k in range(N):
        st = DiagnosticStatus(level=bytes([k % 3]), name=f"/node{k}", message=f"ok {k}", hardware_id="")
        st.values = [KeyValue(key="published:/segway/state", value=str(10 * k)), KeyValue(key="final", value="")]
        diags.append(DiagnosticArray(status=[st]))
    out["/diagnostics"] = ("diagnostic_msgs/msg/DiagnosticArray", diags)
    return out


def _write(path: Path, msgs: dict[str, tuple[str, list[object]]], chunk: int = 4096) -> dict[str, list[int]]:
    """Write ``msgs`` interleaved, topic by topic each step, with the serialiser the graph uses
    (fxts_ros.cdr's own layouts for the 10 kHz types, rclpy for the rest); the log times."""
    w = BagWriter(path, chunk_size=chunk)
    lanes = {t: w.topic(t, type_name, [qos.STREAM]) for t, (type_name, _) in msgs.items()}
    times: dict[str, list[int]] = {t: [] for t in msgs}
    for k in range(N):
        for i, (t, (_type_name, items)) in enumerate(msgs.items()):
            log_ns = T0 + k * 1_000_000 + i
            lanes[t].log(serializer(type(items[k]))(items[k]), log_ns)
            lanes[t].count += 1
            times[t].append(log_ns)
    w.close()
    return times


def _fields(msg: object) -> object:
    """A message as plain values, field by field, whoever decoded it (rclpy, rosbags, mcap_ros2)."""
    if isinstance(msg, (bool, int, float, str)):
        return msg
    if isinstance(msg, (bytes, bytearray)):  # rclpy's ``byte`` field: one byte; the readers give an int
        return msg[0] if len(msg) == 1 else list(msg)
    if hasattr(msg, "tolist"):  # numpy arrays (rosbags, rclpy's fixed arrays) and array.array
        return [_fields(v) for v in msg.tolist()]
    if isinstance(msg, (list, tuple)):
        return [_fields(v) for v in msg]
    if hasattr(msg, "get_fields_and_field_types"):
        names = list(msg.get_fields_and_field_types())
    elif dataclasses.is_dataclass(msg):  # rosbags (constants, upper case, are no fields of the message)
        names = [f.name for f in dataclasses.fields(msg) if f.name != "__msgtype__" and not f.name.isupper()]
    else:
        names = [n for n in getattr(msg, "__slots__", None) or vars(msg) if not n.startswith("_")]
    return {n: _fields(getattr(msg, n)) for n in names}


def test_every_message_reads_back_field_by_field_in_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run.mcap"
    msgs = _messages()
    times = _write(bag, msgs)
    want = {t: [_fields(x) for x in items] for t, (_type, items) in msgs.items()}

    got_mcap: dict[str, list[object]] = {t: [] for t in msgs}
    with open(bag, "rb") as f:
        for _s, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                log_time_order=False):
            got_mcap[channel.topic].append((message.log_time, message.publish_time, message.sequence, _fields(decoded)))
    got_rosbags: dict[str, list[object]] = {t: [] for t in msgs}
    with AnyReader([bag]) as reader:
        for conn, t_ns, raw in reader.messages():
            got_rosbags[conn.topic].append((t_ns, _fields(reader.deserialize(raw, conn.msgtype))))
    for topic in msgs:
        assert [x[0] for x in got_mcap[topic]] == times[topic]  # log time as given
        assert [x[1] for x in got_mcap[topic]] == times[topic]  # publish time: the log time
        assert [x[2] for x in got_mcap[topic]] == list(range(1, N + 1))  # the channel's own count
        assert [x[3] for x in got_mcap[topic]] == want[topic], topic
        assert [x[0] for x in got_rosbags[topic]] == times[topic]
        assert [x[1] for x in got_rosbags[topic]] == want[topic], topic


def test_the_file_keeps_rosbag2s_convention(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    msgs = _messages()
    _write(bag, msgs, chunk=2048)
    with open(bag, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    assert header.profile == "ros2"
    stats = summary.statistics
    assert stats.message_count == N * len(msgs) and stats.channel_count == len(msgs)
    assert len(summary.chunk_indexes) > 2 and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        type_name = msgs[ch.topic][0]
        assert (schema.name, schema.encoding, ch.message_encoding) == (type_name, "ros2msg", "cdr")
        assert schema.data.decode() == msgdefs.schema_text(type_name)
        assert stats.channel_message_counts[ch.id] == N
        offered = bagqos.load_first(ch.metadata["offered_qos_profiles"])
        assert offered is not None and offered.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert ch.metadata["topic_type_hash"] == msgdefs.type_hash(type_name)
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    # The rosbag2 record, with every key rosbag2's (Jazzy) metadata decoder reads.
    (record,) = [r for r in records if r.name == "rosbag2"]
    meta = yaml.safe_load(record.metadata["serialized_metadata"])
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == N * len(msgs) and meta["relative_file_paths"] == ["run.mcap"]
    assert {"nanoseconds"} == set(meta["duration"]) and {"nanoseconds_since_epoch"} == set(meta["starting_time"])
    assert meta["files"][0]["message_count"] == N * len(msgs)
    for key in ("compression_format", "compression_mode", "custom_data"):
        assert key in meta
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == set(msgs)
    for name, t in topics.items():
        md = t["topic_metadata"]
        assert t["message_count"] == N and md["type"] == msgs[name][0] and md["serialization_format"] == "cdr"
        assert md["offered_qos_profiles"][0]["durability"] == "transient_local"
        assert md["type_description_hash"].startswith("RIHS01_")


_KILLED = """
import os, signal, sys
from fxts_bag.bag_writer import BagWriter
w = BagWriter(sys.argv[1], chunk_size=int(sys.argv[3]))
lane = w.topic("/blob", "std_msgs/msg/UInt64", [])
for k in range(int(sys.argv[2])):
    # std_msgs/UInt64 in CDR; the upper bytes vary so that zstd has some work to do.
    lane.log(b"\\x00\\x01\\x00\\x00\\x00\\x00\\x00\\x00" + (k * 2654435761 % (1 << 64)).to_bytes(8, "little"), 1000 + k)
print("written", flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize("chunk", [256 << 10, 4 << 20], ids=["256KiB", "4MiB"])
def test_a_killed_writer_is_repaired_up_to_what_zstd_had_compressed(tmp_path: Path, chunk: int) -> None:
    bag, fixed = tmp_path / "run.mcap", tmp_path / "fixed.mcap"
    n = 150_000  # about 5 MB of records: complete chunks and an open one
    cp = subprocess.run([sys.executable, "-c", _KILLED, str(bag), str(n), str(chunk)], capture_output=True,
                        text=True, timeout=120)
    assert cp.returncode == -signal.SIGKILL and cp.stdout == "written\n", cp.stderr
    assert not is_finalised(bag)
    result = repair(bag, fixed)
    assert is_finalised(fixed) and not result.complete and result.damaged_chunks == 0
    with open(fixed, "rb") as f:
        got = [(msg.log_time, msg.data) for _s, _c, msg in make_reader(f).iter_messages(log_time_order=False)]
    # A prefix of what was written, every byte as written.
    assert got == [(1000 + k, b"\x00\x01\x00\x00\x00\x00\x00\x00" + (k * 2654435761 % (1 << 64)).to_bytes(8, "little"))
                   for k in range(len(got))]
    # What is lost: at most what zstd had not compressed yet (a 128 KiB block), and what the
    # writer's file buffer held; the records of this topic are 47 bytes each.
    record = 1 + 8 + 2 + 4 + 8 + 8 + 16
    assert (n - len(got)) * record <= (128 << 10) + (64 << 10), (n, len(got), result)
    if chunk > (1 << 20):
        assert result.open_chunk_messages > 0  # the open chunk's compressed part was recovered
    assert os.path.getsize(fixed) > 0


def test_a_bag_cut_anywhere_is_not_finalised_and_never_raises(tmp_path: Path) -> None:
    """Wherever a file is cut, ``is_finalised`` answers False (``replay`` and ``repair`` point at
    repair). A cut that left the bytes of a footer whose summary offset points at a record running
    past the end raised ``struct.error`` from the mcap reader: ``repair`` of a truncated bag crashed."""
    from mcap.writer import Writer  # noqa: PLC0415

    whole = tmp_path / "whole.mcap"
    with open(whole, "wb") as f:
        w = Writer(f, chunk_size=512)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data")
        channel = w.register_channel("/x", "cdr", schema)
        for k in range(200):
            w.add_message(channel, log_time=k, publish_time=k, data=b"\x00\x01\x00\x00" + k.to_bytes(8, "little"))
        w.finish()
    data = whole.read_bytes()
    assert is_finalised(whole)
    cut = tmp_path / "cut.mcap"
    for n in range(len(data)):
        cut.write_bytes(data[:n])
        assert not is_finalised(cut), n
