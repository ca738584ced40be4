"""The accumulator fed as a node feeds it (message by message, in the order the recorder got
them) and the same accumulator run over the bag (decoded in bulk) give the same summary, on
synthetic bags and on a real run's bag; and the bulk reader decodes what rosbags decodes."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import LAUNCH, PY, ROOT
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand
from rosbags.highlevel import AnyReader
from synthetic_bag import bag

from fxts_analysis import bagread, summary
from fxts_analysis.guarantee import Premises
from fxts_analysis.period_stats import PeriodAccumulator
from fxts_analysis.scenarios import Numbers, load
from fxts_ros.timebase import stamp_from_ns

NUM = Numbers(name="synthetic", controller_mode="fxt", period_s=0.01, dt_s=0.001, c=0.02, d=0.5,
              x_t_bounds=(10.0, 5.0, 0.3, 31.4), u_max=25.0, um_max=15.0, duration_s=0.05)


def _ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def node_feed(path: Path, numbers: Numbers, premises: Premises, namespace: str = "/"):
    """What a node subscribed to the run's topics does: every message as it came (here: in the
    bag's order, decoded by rosbags one by one), the plant's frame only, plain values in."""
    state_t, _v, reference_t, status_t = summary.run_topics(namespace)
    acc = PeriodAccumulator(numbers, premises)
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic in (state_t, reference_t, status_t)]
        cache: dict = {}
        for conn, _t, raw in reader.messages(connections=conns):
            try:
                m = reader.deserialize(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - rosbags and Fast CDR disagree on a trailing padding
                m = summary._decode_mcap_ros2(cache, conn, raw)
            if conn.topic == state_t and m.header.frame_id in bagread.PLANT_FRAMES:
                acc.on_state(int(m.step), _ns(m.header), m.p, m.v, m.theta, m.omega)
            elif conn.topic == reference_t and m.header.frame_id in bagread.PLANT_FRAMES:
                acc.on_reference(int(m.period), _ns(m.header), list(m.z_reset), list(m.z_target), m.u_m,
                                 bool(m.feasible), int(m.status), solve_time_s=m.solve_time_s)
            elif conn.topic == status_t:
                acc.on_status(int(m.step), _ns(m.header), m.h, m.slack, m.u_l, m.u_m, m.u, int(m.qp_status),
                              mode=int(m.mode), solve_time_s=m.solve_time_s)
    return acc.finish()


def _write(path: Path, *, shuffle: bool = False, foreign: bool = True) -> Path:
    """Five periods of 10 steps: a trajectory that ends some periods within c and some not, plans
    (one infeasible, one repeated), statuses with slack, saturation and a relaxation; ``foreign``
    adds an outside state, plan and command; ``shuffle`` records a period's last status after the
    state that ends it (a cross-process recording)."""
    rng = np.random.default_rng(5)
    with bag(path, (("/segway/state", "fxts_msgs/msg/SegwayState"),
                    ("/segway/voltage", "fxts_msgs/msg/VoltageCommand"),
                    ("/fxts/reference", "fxts_msgs/msg/PlannerReference"),
                    ("/fxts/controller_status", "fxts_msgs/msg/ControllerStatus"))) as add:
        held = None
        for k in range(51):
            stamp = stamp_from_ns(k * 1_000_000)
            p = 0.01 * k + (0.03 if k == 30 else 0.0)
            s = SegwayState(step=k, p=p, v=0.1, theta=0.29 + 0.02 * math.sin(k), omega=0.0)
            s.header.stamp, s.header.frame_id = stamp, "base_link"
            add("/segway/state", s)
            if held is not None:
                add("/fxts/controller_status", held)
                held = None
            if k % 10 == 0:
                for rep in range(2 if k == 20 else 1):
                    ref = PlannerReference(period=k // 10, step=k, feasible=k != 30, status=0 if k != 30 else 2,
                                           z_reset=[p, 0.1, 0.29, 0.0], z_target=[0.01 * (k + 10), 0.1, 0.29, 0.0],
                                           u_m=1.0, solve_time_s=1e-3 * (k + 1) + rep)
                    ref.header.stamp, ref.header.frame_id = stamp, "base_link"
                    add("/fxts/reference", ref)
            cmd = VoltageCommand(step=k, u=25.0 if k == 17 else float(rng.uniform(-5, 5)))
            cmd.header = s.header
            add("/segway/voltage", cmd)
            st = ControllerStatus(step=k, period=k // 10, h=-1e-4 * (10 - k % 10), slack=float(k % 3 == 0) * (k + 1.0),
                                  u=cmd.u, qp_status=1 if k == 23 else 0, solve_time_s=2e-6 * (1 + k % 4))
            st.header = s.header
            if shuffle and k % 10 == 9:
                held = st
            else:
                add("/fxts/controller_status", st)
        if foreign:
            for topic, msg in (("/segway/state", SegwayState(step=7, p=9.0)),
                               ("/fxts/reference", PlannerReference(period=2, z_target=[9.0, 0, 0, 0])),
                               ("/segway/voltage", VoltageCommand(step=7, u=99.0))):
                msg.header.frame_id = "injector"
                add(topic, msg)
    return path


PREM = Premises(mode="fxt", alpha=10.0, mu=2.0, k=0.33, r=0.5, r_bar=2.0, slack_floor=0.0, u_max=25.0, period_s=0.01)


@pytest.mark.parametrize("shuffle", [False, True])
def test_the_nodes_summary_is_the_bags_on_a_synthetic_run(tmp_path: Path, shuffle: bool) -> None:
    path = _write(tmp_path / "run.mcap", shuffle=shuffle)
    from_bag = summary.summarize(path, NUM, premises=PREM, wall_time_s=1.0)
    _none, facts = summary.read_bag(path, NUM, stats=False)
    live = summary.summary_from(node_feed(path, NUM, PREM), facts, NUM, wall_time_s=1.0)
    if shuffle:
        # The node saw each period's last status after the period had ended (late, left out of
        # the record); the bag is fed by step, so it has them. Everything else is the same.
        assert live["late_statuses"] == 5 and from_bag["late_statuses"] == 0
        assert [p["failed_premises"].get("status_recorded") for p in live["periods"]] == [9, 19, 29, 39, 49]
        for a, b in zip(live["periods"], from_bag["periods"]):
            assert a["dist_to_target"] == b["dist_to_target"]
        return
    assert json.dumps(live, sort_keys=True) == json.dumps(from_bag, sort_keys=True)
    assert [(p["guarantee"], p["failed_premise"], p["failed_step"]) for p in from_bag["periods"]] == [
        ("guaranteed", None, None), ("observed", "unsaturated", 17), ("violated", "qp_solved", 23),
        ("observed", "plan_feasible", 30), ("observed", "assumption3", 42)]
    assert from_bag["guarantee"]["periods"] == {"guaranteed": 1, "observed": 3, "violated": 1}
    assert from_bag["planner_status_counts"] == {"optimal": 5, "infeasible": 1}
    assert from_bag["bad_input"]["foreign_states_recorded"] == 1
    assert from_bag["bad_input"]["foreign_references_recorded"] == 2  # another frame, and a repeat


def test_the_bulk_reader_decodes_what_rosbags_decodes(tmp_path: Path) -> None:
    path = _write(tmp_path / "run.mcap")
    fast, slow = summary.load_run(path), summary.load_run_rosbags(path)
    for name in ("state_step", "state_t_ns", "x", "u_applied", "cmd_step", "u", "u_l", "u_m", "status_t_ns", "h",
                 "qp_status", "ctl_mode", "ctl_solve_s"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    for name in ("references", "recorded", "qp_names", "plan_names", "foreign_states", "foreign_commands",
                 "foreign_references", "bad_commands"):
        assert getattr(fast, name) == getattr(slow, name), name


def test_a_channel_not_in_the_fixed_layout_and_a_chunk_without_index_are_read_one_by_one(tmp_path: Path,
                                                                                           monkeypatch) -> None:
    path = _write(tmp_path / "run.mcap")
    want = summary.summarize(path, NUM, premises=PREM, wall_time_s=1.0)
    real_open = bagread.open_index

    def without_layouts(p):  # as if the bag held another version of the three messages
        index = real_open(p)
        for ch in index.channels.values():
            ch.layout = None
        return index

    monkeypatch.setattr(bagread, "open_index", without_layouts)
    assert summary.summarize(path, NUM, premises=PREM, wall_time_s=1.0) == want

    def without_message_index(p):
        index = real_open(p)
        for ci in index.chunks:
            ci.message_index_length = 0
        return index

    monkeypatch.setattr(bagread, "open_index", without_message_index)
    assert summary.summarize(path, NUM, premises=PREM, wall_time_s=1.0) == want


def test_the_layouts_come_from_the_bags_own_schemas() -> None:
    from fxts_bag import msgdefs

    for name, first in (("fxts_msgs/msg/SegwayState", ("uint64", "step")),
                        ("fxts_msgs/msg/VoltageCommand", ("uint64", "step")),
                        ("fxts_msgs/msg/ControllerStatus", ("uint64", "step"))):
        layout = bagread.fixed_layout(name, msgdefs.schema_text(name))
        assert layout is not None and layout[0] == first, name
    assert bagread.fixed_layout("fxts_msgs/msg/ControllerStatus", msgdefs.schema_text(
        "fxts_msgs/msg/ControllerStatus"))[-2:] == (("uint8", "qp_status"), ("float64", "solve_time_s"))
    # A string or an array after the header: not a fixed layout (decoded one by one).
    for name in ("fxts_msgs/msg/PlannerReference", "diagnostic_msgs/msg/DiagnosticArray"):
        assert bagread.fixed_layout(name, msgdefs.schema_text(name)) is None


def test_another_version_of_a_message_is_read_by_its_own_schema(tmp_path: Path) -> None:
    """A bag whose SegwayState has one field fewer (no u_applied, no lockstep): read in bulk by its
    schema, the same states as the generic decoder gives."""
    from mcap.writer import Writer

    schema = ("std_msgs/Header header\nuint64 step\nfloat64 p\nfloat64 v\nfloat64 theta\nfloat64 omega\n"
              + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
              + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")
    path = tmp_path / "old.mcap"
    import struct as st

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("fxts_msgs/msg/SegwayState", "ros2msg", schema.encode())
        cid = w.register_channel("/segway/state", "cdr", sid, {})
        for k in range(50):
            body = st.pack("<4siII", b"\x00\x01\x00\x00", 0, k * 1000, 10) + b"base_link\x00" + b"\x00" * 2
            body += st.pack("<Qdddd", k, 0.1 * k, -0.2 * k, 0.01 * k, 1.0)
            w.add_message(cid, log_time=k, publish_time=k, data=body)
        w.finish()
    index = bagread.open_index(path)
    assert bagread.fixed_layout(index.channels[cid].type_name, index.channels[cid].schema) is not None
    (batch,) = list(bagread.iter_batches(index, ["/segway/state"]))
    fixed = batch.fixed["/segway/state"]
    np.testing.assert_array_equal(fixed["step"], np.arange(50))
    np.testing.assert_array_equal(fixed["p"], 0.1 * np.arange(50))
    assert fixed["plant"].all() and np.array_equal(fixed["t_ns"], np.arange(50) * 1000)
    index.channels[cid].layout = None  # the generic decoder: the same values
    (slow,) = list(bagread.iter_batches(index, ["/segway/state"]))
    assert [m.p for _k, m in slow.decoded["/segway/state"]] == list(fixed["p"])


def test_a_real_runs_bag_the_node_and_the_launchers_summary_agree(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cp = subprocess.run([PY, str(LAUNCH), "run", "--scenario", "paper1", "--duration", "0.6", "--out", str(out),
                         "--no-plots", "--quiet", "--timeout", "120"], cwd=ROOT, capture_output=True, text=True,
                        timeout=300)
    assert cp.returncode == 0, cp.stdout + cp.stderr
    written = json.loads((out / "summary.json").read_text())
    numbers = load("paper1", duration_s=0.6).numbers()
    premises = Premises.for_run(out, numbers)
    _none, facts = summary.read_bag(out / "run.mcap", numbers, stats=False)
    from fxts_bringup.run_outputs import mark_partial  # what the launcher adds: whether the run is partial

    live = mark_partial(summary.summary_from(node_feed(out / "run.mcap", numbers, premises), facts, numbers,
                                             wall_time_s=written["wall_time_s"], composition=written["composition"]),
                        numbers)
    assert json.dumps(live, sort_keys=True) == json.dumps(written, sort_keys=True)
    assert written["periods_completed"] == 3 and written["late_statuses"] == 0
    assert sum(written["guarantee"]["periods"].values()) == 3
    assert written["guarantee"]["premises"]["alpha"] == pytest.approx(0.66 / (0.67 * 0.2))  # mu k / ((1-k) T)


def test_with_the_records_and_the_recordings_facts_the_bag_is_not_read(tmp_path: Path) -> None:
    path = _write(tmp_path / "run.mcap")
    stats, facts = summary.read_bag(path, NUM, premises=PREM)
    want = summary.summarize(path, NUM, premises=PREM, wall_time_s=1.0)
    path.unlink()
    assert summary.summarize(path, NUM, stats=stats, facts=facts, wall_time_s=1.0) == want
