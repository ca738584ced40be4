"""End to end: two launcher runs in parallel -> MCAP -> summary; two readers; replay; inspection."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import HERE, LAUNCH, PY, ROOT
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from fxts_bringup.processes import ros_env


def read_ros2_messages(path: str, topics: list[str] | None = None):
    """Decoded messages with mcap_ros2 (one reader; rosbags is the other)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages(topics=topics):
            yield channel.topic, msg

DURATION = "0.3"
X0 = {"a": [-1.0, 0.0, 0.1, 0.3], "b": [-0.5, 0.0, 0.05, 0.0]}
KEYS = ("scenario controller_mode sim_time_s wall_time_s steps periodic_safety max_dist_ratio max_abs_u "
        "left_safe_set first_mpc_infeasible_period periods messages_recorded messages_published").split()


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """Two short paper1 runs at the same time, with different initial states."""
    base = tmp_path_factory.mktemp("runs")
    procs = {}
    for name, x0 in X0.items():
        argv = [PY, LAUNCH, "run", "--scenario", "paper1", "--out", base / name, "--duration", DURATION,
                "--set", f"segway_sim.x0={json.dumps(x0)}", "--timeout", "120"]
        procs[name] = subprocess.Popen([str(a) for a in argv], cwd=ROOT, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True, start_new_session=True)
    out = {}
    try:
        for name, p in procs.items():
            stdout, stderr = p.communicate(timeout=180)
            out[name] = (base / name, subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    return out


def test_runs_complete_on_distinct_domains(runs) -> None:
    ids = set()
    for name, (d, cp) in runs.items():
        assert cp.returncode == 0, f"{name}: {cp.stdout}\n{cp.stderr}"
        ids.add(int(re.search(r"ROS domain id (\d+)", cp.stdout).group(1)))
        for f in ("run.mcap", "summary.json", "fig2.png", "fig3.png", "report.md", "params.yaml"):
            assert (d / f).is_file(), f
        assert "bag:" in cp.stdout and "summary:" in cp.stdout
        # The recorder's status came over ROS: the end-of-run line has its counts, and nothing
        # hidden is left beside the run's files.
        s = json.loads((d / "summary.json").read_text())
        counts = s["messages_recorded"]
        assert f"recorded {sum(counts.values())} messages on {len(counts)} topics" in cp.stdout, cp.stdout
        assert not [p.name for p in d.iterdir() if p.name.startswith(".")]
    assert len(ids) == 2


def test_summary_keys_and_counts(runs) -> None:
    for _name, (d, _cp) in runs.items():
        s = json.loads((d / "summary.json").read_text())
        for k in KEYS:
            assert k in s, k
        assert s["scenario"] == "paper1"
        assert s["sim_time_s"] == pytest.approx(float(DURATION))
        assert s["steps"] == round(float(DURATION) / 1e-4)
        assert [p["i"] for p in s["periods"]] == [1]
        for topic in ("/segway/state", "/clock", "/segway/voltage", "/fxts/controller_status", "/fxts/reference"):
            assert s["messages_recorded"][topic] == s["messages_published"][topic], topic
        assert s["messages_recorded"]["/segway/state"] == s["steps"] + 1


def test_no_cross_talk(runs) -> None:
    """Each bag holds only its own run: its initial state, one plant, one run's step count."""
    for name, (d, _cp) in runs.items():
        states = list(read_ros2_messages(str(d / "run.mcap"), topics=["/segway/state"]))
        steps = [m.step for _t, m in states]
        assert steps == list(range(len(steps))), "one monotone sequence of steps: one plant"
        first = states[0][1]
        assert [first.p, first.v, first.theta, first.omega] == X0[name]


def test_two_readers_decode_everything(runs) -> None:
    d, _cp = runs["a"]
    bag = d / "run.mcap"
    counts_mcap: dict[str, int] = {}
    for topic, msg in read_ros2_messages(str(bag)):
        assert msg is not None
        counts_mcap[topic] = counts_mcap.get(topic, 0) + 1
    counts_rosbags: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts_rosbags[conn.topic] = counts_rosbags.get(conn.topic, 0) + 1
    summary = json.loads((d / "summary.json").read_text())
    assert counts_mcap == counts_rosbags == summary["messages_recorded"]
    assert {"/rosout", "/diagnostics", "/clock"} <= set(counts_mcap)


def test_replay_delivers_every_message(runs, domain_id, procs) -> None:
    d, _cp = runs["a"]
    recorded = json.loads((d / "summary.json").read_text())["messages_recorded"]
    topics = ["/segway/state", "/clock", "/segway/voltage", "/fxts/controller_status", "/fxts/reference"]
    expected = {t: recorded[t] for t in topics}
    sub = procs.start([PY, HERE / "count_sub.py", json.dumps(expected), "60"], domain_id=domain_id)
    assert sub.stdout.readline().strip() == "ready"
    rep = procs.start([PY, LAUNCH, "replay", d / "run.mcap", "--rate", "0", "--domain-id", str(domain_id),
                       "--wait-subscribers", "1", "--topics", *topics], domain_id=domain_id)
    rep_out, rep_err = rep.communicate(timeout=90)
    assert rep.returncode == 0, rep_err
    out, err = sub.communicate(timeout=90)
    assert json.loads(out.strip().splitlines()[-1]) == expected, err


def test_invalid_command_lines_exit_2(tmp_path: Path) -> None:
    cases = [
        ["--scenario", "paper9"],
        ["--scenario", "paper1", "--set", "segway_sim.x0"],
        ["--scenario", "paper1", "--set", "nobody.x=1"],
        ["--scenario", "paper1", "--set", "segway_sim.dt=0.00015"],
        ["--scenario", "paper1", "--set", "fxts_planner.c=0.7", "--set", "fxts_controller.c=0.7"],
    ]
    for extra in cases:
        cp = subprocess.run([PY, LAUNCH, "run", "--out", tmp_path / "x", *extra], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
        assert cp.returncode == 2, (extra, cp.stdout, cp.stderr)
        assert len(cp.stderr.strip().splitlines()) == 1 and cp.stderr.startswith("launch.py: "), cp.stderr


def test_reset_radius_is_a_planner_parameter_validated_before_start(tmp_path: Path) -> None:
    cp = subprocess.run([PY, LAUNCH, "run", "--out", tmp_path / "x", "--scenario", "paper1",
                         "--set", "fxts_planner.reset_radius=-1"], cwd=ROOT, capture_output=True, text=True,
                        timeout=60)
    assert cp.returncode == 2, (cp.stdout, cp.stderr)
    assert cp.stderr.startswith("launch.py: fxts_planner") and "reset_radius" in cp.stderr, cp.stderr
    assert not (tmp_path / "x" / "run.mcap").exists()


REPLAY_RATE = 0.0015  # the 0.3 s bag replayed over 200 s: it outlives every tool, and is stopped


def test_inspection_tools_on_a_replay(runs, domain_id, procs) -> None:
    d, _cp = runs["b"]
    dom = str(domain_id)
    clock_ns = [m.clock.sec * 10**9 + m.clock.nanosec for _t, m in read_ros2_messages(str(d / "run.mcap"), ["/clock"])]
    # Paced by simulated time (the recording's wall-clock gaps vary with the machine's load), slow
    # enough to be still publishing whatever the tools take; the test stops it when done.
    expected_hz = (len(clock_ns) - 1) / ((clock_ns[-1] - clock_ns[0]) / 1e9 / REPLAY_RATE)
    rep = procs.start([PY, LAUNCH, "replay", d / "run.mcap", "--clock", "sim", "--rate", str(REPLAY_RATE),
                       "--domain-id", dom, "--topics", "/segway/state", "/clock", "--wait-subscribers", "1"],
                      domain_id=domain_id)
    tools = {
        "echo": procs.start([PY, LAUNCH, "echo", "/segway/state", "--count", "3", "--timeout", "60",
                             "--domain-id", dom], domain_id=domain_id),
        # --duration counts from hz's own start: start-up and discovery included.
        "hz": procs.start([PY, LAUNCH, "hz", "/clock", "--duration", "15", "--domain-id", dom],
                          domain_id=domain_id),
    }
    out = {}
    for name, p in tools.items():
        stdout, stderr = p.communicate(timeout=90)
        assert p.returncode == 0, (name, stderr)
        out[name] = stdout
    assert out["echo"].count("---") == 3 and "theta:" in out["echo"]
    # The replay starts once echo has subscribed: it prints the first states, none dropped.
    assert re.findall(r"^step: (\d+)$", out["echo"], re.M) == ["0", "1", "2"], out["echo"]
    # The rate hz measures is the replay's pacing: (n - 1) clocks over span / rate (15 Hz here; an
    # unpaced replay would show thousands, or nothing once it is done).
    rates = sorted(float(m) for m in re.findall(r"average rate: ([\d.]+) Hz", out["hz"]) if float(m) > 0)
    assert rates, out["hz"]
    assert 0.5 * expected_hz <= rates[len(rates) // 2] <= 1.5 * expected_hz, (expected_hz, out["hz"])
    # `topics list` is a snapshot after --wait seconds of discovery; a fresh participant has
    # (rarely, seen once in CI) discovered nothing within 3 s: look again while the replay runs.
    deadline = time.monotonic() + 90
    while True:
        assert rep.poll() is None, "the replay ended before the listing"
        cp = subprocess.run([PY, LAUNCH, "topics", "list", "-v", "--wait", "3", "--domain-id", dom],
                            env=ros_env(domain_id), capture_output=True, text=True, timeout=60)
        assert cp.returncode == 0, cp.stderr
        if "/segway/state [" in cp.stdout or time.monotonic() > deadline:
            break
    assert "/segway/state [fxts_msgs/msg/SegwayState]" in cp.stdout
    assert "pub /fxts_replay: reliable, transient_local" in cp.stdout
    rep.send_signal(signal.SIGINT)
    rep_out, rep_err = rep.communicate(timeout=60)
    assert rep.returncode == 130, rep_err  # stopped by the signal, not finished by itself
    assert re.search(r"interrupted: \d+ messages in", rep_out), rep_out


def test_a_failing_run_exits_nonzero_with_one_message(tmp_path: Path) -> None:
    # 60 s simulated: the composed loop runs at about real time, so 4 s of wall time can never
    # see it through (a 5 s run raced the time-out and sometimes finished).
    cp = subprocess.run([PY, LAUNCH, "run", "--scenario", "paper1", "--out", tmp_path / "f", "--duration", "60",
                         "--timeout", "4", "--quiet", "--no-plots"], cwd=ROOT, capture_output=True, text=True,
                        timeout=90)
    assert cp.returncode == 1, (cp.stdout, cp.stderr)
    assert cp.stderr.count("launch.py: run failed:") == 1 and "within 4 s" in cp.stderr, cp.stderr
    # The time-out is written into the summary like any other fault, with what was recorded.
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert s["aborted"] == "the run did not finish within 4 s of wall time (--timeout)"
    assert 0.0 <= s["sim_time_s"] < 60.0  # within 4 s the graph may not even have connected
    assert s["messages_missing"] == {}


def test_realtime_run_end_to_end(tmp_path: Path) -> None:
    """``--mode realtime`` at a coarse dt (1 ms; 10 kHz is not held in Python): the plant follows the
    wall clock, the planner plans once per period from a state of that period and reports its
    solve time (late periods counted), the controller answers states in order, each at most once."""
    out = tmp_path / "rt"
    cp = subprocess.run([PY, LAUNCH, "run", "--scenario", "paper1", "--out", out, "--mode", "realtime",
                         "--set", "segway_sim.dt=0.001", "--duration", "0.6", "--no-plots", "--timeout", "120"],
                        cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert cp.returncode == 0, (cp.stdout, cp.stderr)
    assert "realtime" in cp.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["aborted"] is None and s["steps"] == 600 and s["messages_missing"] == {}
    bag = str(out / "run.mcap")
    diag = {}
    for _t, m in read_ros2_messages(bag, ["/diagnostics"]):
        for st in m.status:
            diag[st.name] = {kv.key: kv.value for kv in st.values}
    assert diag["/segway_sim"]["finished"] == "1"
    assert float(diag["/segway_sim"]["wall_s"]) >= 0.6  # paced by the wall clock
    states = [m for _t, m in read_ros2_messages(bag, ["/segway/state"])]
    assert [m.step for m in states] == list(range(601)) and not any(m.lockstep for m in states)
    refs = [m for _t, m in read_ros2_messages(bag, ["/fxts/reference"])]
    periods = [m.period for m in refs]
    assert periods[:3] == [0, 1, 2] and periods == sorted(set(periods)), periods
    for m in refs:  # the plan of period i was made from a state of period i
        assert 200 * m.period <= m.step < 200 * (m.period + 1), (m.period, m.step)
        assert 0.0 < m.solve_time_s < 60.0
    assert float(diag["/fxts_planner"]["max_solve_ms"]) == pytest.approx(
        max(m.solve_time_s for m in refs) * 1e3, abs=1e-3)
    assert int(diag["/fxts_planner"]["late_periods"]) == sum(m.step != 200 * m.period for m in refs)
    cmds = [m.step for _t, m in read_ros2_messages(bag, ["/segway/voltage"])]
    assert cmds and cmds == sorted(set(cmds)), "the controller answers each state at most once, in order"
    superseded = int(diag["/fxts_controller"]["superseded_states"])
    ignored = int(diag["/fxts_controller"]["ignored_states"])
    # Every state reached the controller in sequence (none ignored) and was answered or superseded
    # by a newer one that arrived with it; only the last few can have been taken after the
    # controller's last answer, when its stop came right after the plant's end.
    assert ignored == 0
    assert 601 - 5 <= len(cmds) + superseded <= 601, (len(cmds), superseded)
