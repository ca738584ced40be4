"""The recorder against a synthetic high-rate publisher: everything published is recorded."""

from __future__ import annotations

import json
import re
import signal
import time
from pathlib import Path

import pytest
from conftest import HERE, PY, recorder_argv
from mcap.reader import make_reader

from fxts_analysis import summary

STEPS = 15000  # 4 messages per step: 60k messages
RESUB_STEPS = 60000


def _wait_ready(status, proc, timeout_s: float = 20.0) -> None:
    """Until the recorder says READY on its status topic."""
    st = status.wait_for(lambda st: st.state in ("ready", "recording"), timeout_s,
                         alive=lambda: None if proc.poll() is None else "exited")
    assert proc.poll() is None, proc.stderr.read()
    assert st is not None, "recorder not ready"


@pytest.mark.parametrize("publishers", [1, 2])
def test_recorder_records_every_message(tmp_path: Path, domain_id: int, procs, recorder_status,
                                        publishers: int) -> None:
    """Two publisher processes offer about twice the rate one can (each about 20k messages/s)."""
    bag = tmp_path / "run.mcap"
    rec = procs.start(recorder_argv(bag), domain_id=domain_id)
    _wait_ready(recorder_status, rec)
    pubs = [procs.start([PY, HERE / "synthetic_pub.py", str(STEPS)], domain_id=domain_id)
            for _ in range(publishers)]
    published = {"published": {}, "seconds": 0.0}
    for pub in pubs:
        out, err = pub.communicate(timeout=120)
        assert pub.returncode == 0, err
        one = json.loads(out.strip().splitlines()[-1])
        for topic, n in one["published"].items():
            published["published"][topic] = published["published"].get(topic, 0) + n
        published["seconds"] = max(published["seconds"], one["seconds"])
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout=60) == 0, rec.stderr.read()

    recorded, span_s = summary.recorded_counts(bag)
    for topic, n in published["published"].items():
        assert recorded.get(topic) == n, (topic, recorded, published)
    total = sum(published["published"].values())
    print(f"\nrecorder: {total} messages published in {published['seconds']:.2f} s "
          f"({total / published['seconds']:.0f}/s offered), recorded over {span_s:.2f} s "
          f"({sum(recorded.values()) / span_s:.0f}/s)")

    # rosbag2 convention: profile, schema encodings and names, cdr, offered QoS metadata.
    with open(bag, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        s = reader.get_summary()
    assert header.profile == "ros2"
    assert s.statistics.message_count == sum(recorded.values())
    for ch in s.channels.values():
        schema = s.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr"
        assert schema.encoding == "ros2msg"
        assert schema.name.count("/") == 2 and "/msg/" in schema.name
        assert "reliability: reliable" in ch.metadata["offered_qos_profiles"]
    state_schema = next(s.schemas[c.schema_id] for c in s.channels.values() if c.topic == "/segway/state")
    text = state_schema.data.decode()
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "MSG: builtin_interfaces/Time\n" in text

    # The status the recorder published last: DONE, with the counts of the bag.
    done = recorder_status.latest()
    assert done is not None and done.state == "done", done
    assert done.counts == recorded and done.messages == sum(recorded.values())
    assert done.bag == str(bag) and done.live_view is None


def test_resubscription_records_each_message_once(tmp_path: Path, domain_id: int, procs, recorder_status) -> None:
    """A best-effort publisher joins a reliable stream: the recorder re-subscribes compatibly; while
    the old and the new subscription both receive, every message is still written exactly once."""
    from rclpy.serialization import deserialize_message

    from fxts_msgs.msg import SegwayState

    bag = tmp_path / "run.mcap"
    rec = procs.start(recorder_argv(bag), domain_id=domain_id)
    _wait_ready(recorder_status, rec)
    # Unpaced, so the recorder has a backlog while it re-subscribes. The steady stream publishes
    # half its states, then holds until the recorder's second subscription has matched it: the
    # other half goes out while the old and the new subscription both receive.
    steady = procs.start([PY, HERE / "resub_pub.py", "1", str(RESUB_STEPS), "0", "reliable",
                          "--hold-at", str(RESUB_STEPS // 2)], domain_id=domain_id)
    assert steady.stdout.readline().strip() == "publishing"  # the reliable stream is being recorded
    joiner = procs.start([PY, HERE / "resub_pub.py", "2", "500", "500", "best_effort"], domain_id=domain_id)
    for pub in (steady, joiner):
        out, err = pub.communicate(timeout=90)
        assert pub.returncode == 0, err
    assert out  # the joiner's JSON line
    rec.send_signal(signal.SIGINT)
    _out, err = rec.communicate(timeout=60)
    assert rec.returncode == 0, err
    resub = re.findall(r"\[INFO\] \[([\d.]+)\] \[fxts_recorder\]: /segway/state: a publisher offers less; "
                       r"re-subscribing compatibly", err)
    assert len(resub) == 1, err
    t_resub_ns = round(float(resub[0]) * 1e9)

    steps: dict[float, list[int]] = {1.0: [], 2.0: []}
    with open(bag, "rb") as f:
        # In the order written (log time is when the recorder took a message): while both
        # subscriptions receive, the copy written is the one taken first, so one publisher's
        # messages need not follow their publication order there.
        records = [(message.log_time, message.data)
                   for _schema, _channel, message in make_reader(f).iter_messages(topics=["/segway/state"],
                                                                                  log_time_order=False)]
    for _t, data in records:
        msg = deserialize_message(data, SegwayState)
        steps[msg.p].append(msg.step)
    got = sorted(steps[1.0])
    # The overlap the test is about: the reliable stream was recorded before and after the
    # re-subscription (log times are the recorder's wall clock, like the log line's stamp).
    steady_times = [t for t, data in records if deserialize_message(data, SegwayState).p == 1.0]
    assert steady_times[0] < t_resub_ns < steady_times[-1]
    assert sum(t > t_resub_ns for t in steady_times) >= RESUB_STEPS // 2
    missing, duplicated = RESUB_STEPS - len(set(got)), len(got) - len(set(got))  # each step exactly once
    assert got == list(range(RESUB_STEPS)), f"the reliable stream: {missing} missing, {duplicated} duplicated"
    assert len(set(steps[2.0])) == len(steps[2.0]) > 0, "the best-effort stream: each message at most once"


@pytest.mark.parametrize("publisher_alive", [True, False], ids=["publisher_alive", "publisher_gone"])
def test_stopping_recorder_waits_for_what_final_diagnostics_promise(
    tmp_path: Path, domain_id: int, procs, recorder_status, publisher_alive: bool
) -> None:
    # 10 states sent, 15 promised: 5 can never come. While their publisher lives the recorder
    # waits for them (up to owed_wait_s) and then names them; once it is gone, it does not wait.
    bag = tmp_path / "run.mcap"
    rec = procs.start([*recorder_argv(bag), "-p", "owed_wait_s:=2.0"], domain_id=domain_id)
    _wait_ready(recorder_status, rec)
    pub = procs.start([PY, HERE / "promise_pub.py", "10", "15", "60" if publisher_alive else "0"],
                      domain_id=domain_id)
    assert pub.stdout.readline().strip() == "sent"
    if not publisher_alive:
        pub.communicate(timeout=30)
    t_stop = time.monotonic()
    rec.send_signal(signal.SIGINT)
    _out, err = rec.communicate(timeout=60)
    waited = time.monotonic() - t_stop
    assert rec.returncode == 0, err
    if publisher_alive:
        assert "messages still owed after 2 s: /segway/state 5" in err, err
        assert waited >= 2.0
    else:
        assert "still owed" not in err, err
    recorded, _span = summary.recorded_counts(bag)  # from the summary section: finalised
    assert recorded["/segway/state"] == 10
