"""``topics``, ``echo`` and ``hz`` as a user meets them on a live graph.

Live data by default (a VOLATILE subscription, as ``ros2 topic echo``), the publishers' stored
history only with ``echo --history``; ``hz``'s first second is the live rate, not a burst of
history; a topic without publisher is said to be waited for; a domain id out of range is one line
with exit 2; and ``topics list -v`` during a run finds the run by itself, lists every node's
endpoints once discovery has settled, with counts that match the lines and no ``unknown``.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import HERE, LAUNCH, PY, ROOT

from fxts_bringup.processes import ros_env
from fxts_bringup.recorder_watch import RecorderWatch

STORED = 5000  # states published before any tool joins (the plant's TRANSIENT_LOCAL history)
RATE = 200.0  # live states a second afterwards


@pytest.fixture
def history_pub(procs, domain_id):
    pub = procs.start([PY, HERE / "history_pub.py", str(STORED), str(RATE)], domain_id=domain_id)
    assert pub.stdout.readline().strip() == "live"
    return pub


def _tool(domain_id: int, *args: str | Path, timeout: float = 90) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PY, LAUNCH, *map(str, args)], env=ros_env(domain_id), cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def _steps(text: str) -> list[int]:
    return [int(s) for s in re.findall(r"^step: (\d+)$", text, re.M)]


def test_echo_shows_live_data_and_the_stored_history_only_on_request(history_pub, domain_id) -> None:
    live = _tool(domain_id, "echo", "/segway/state", "--count", "3", "--timeout", "60", "--domain-id", domain_id)
    assert live.returncode == 0, live.stderr
    steps = _steps(live.stdout)
    assert len(steps) == 3 and min(steps) >= STORED, live.stdout  # published after echo joined
    stored = _tool(domain_id, "echo", "/segway/state", "--timeout", "20", "--history", "--domain-id", domain_id)
    assert stored.returncode == 0, stored.stderr
    steps = _steps(stored.stdout)
    assert steps[:3] == [0, 1, 2] and steps == list(range(len(steps))), stored.stdout  # the history, from its start
    # --count N: the newest N stored messages (--count 1: the newest one), not the oldest.
    newest = _tool(domain_id, "echo", "/segway/state", "--count", "3", "--timeout", "60", "--history",
                   "--domain-id", domain_id)
    assert newest.returncode == 0, newest.stderr
    steps = _steps(newest.stdout)
    assert len(steps) == 3 and steps[0] >= STORED - 1 and steps == list(range(steps[0], steps[0] + 3)), newest.stdout


def test_hz_measures_the_live_rate_from_its_first_second(history_pub, domain_id) -> None:
    # --duration counts from the command's start: room for start-up and discovery on a busy machine.
    cp = _tool(domain_id, "hz", "/segway/state", "--duration", "6", "--domain-id", domain_id)
    assert cp.returncode == 0, cp.stderr
    rates = [float(r) for r in re.findall(r"average rate: ([\d.]+) Hz", cp.stdout)]
    assert len(rates) >= 2, cp.stdout
    # The stored 5,000 states would read as thousands of Hz in the first second.
    assert all(r < 2 * RATE for r in rates) and rates[-1] > 0.5 * RATE, cp.stdout


@pytest.mark.parametrize("tool", [("echo", "--timeout"), ("hz", "--duration")])
def test_a_topic_without_publisher_is_said_to_be_waited_for_within_the_bound(domain_id, tool) -> None:
    name, bound = tool
    t0 = time.monotonic()
    cp = _tool(domain_id, name, "/nobody/here", bound, "2", "--domain-id", domain_id)
    assert cp.returncode == 1, (cp.stdout, cp.stderr)
    assert f"[{name}] waiting for a publisher on /nobody/here (domain {domain_id}; up to 2 s) ..." in cp.stderr
    assert cp.stderr.strip().splitlines()[-1] == (
        f"launch.py {name}: no publisher of /nobody/here discovered on domain {domain_id} within 2 s")
    assert "Traceback" not in cp.stderr and time.monotonic() - t0 < 60


@pytest.mark.parametrize("command", [["echo", "/segway/state"], ["hz", "/clock"], ["topics", "list"],
                                     ["replay", "x.mcap"]])
def test_a_domain_id_out_of_range_is_one_line_with_exit_2(command: list[str]) -> None:
    cp = subprocess.run([PY, LAUNCH, *command, "--domain-id", "300"], cwd=ROOT, capture_output=True, text=True,
                        timeout=60)
    assert cp.returncode == 2, (cp.stdout, cp.stderr)
    assert cp.stderr == "launch.py: --domain-id must be in 0..232, got 300\n"


def test_run_dir_that_is_not_live_is_one_line_with_exit_2(tmp_path: Path) -> None:
    cp = subprocess.run([PY, LAUNCH, "echo", "/segway/state", "--run", tmp_path], cwd=ROOT, capture_output=True,
                        text=True, timeout=60)
    assert cp.returncode == 2, (cp.stdout, cp.stderr)
    assert cp.stderr.startswith(f"launch.py: --run {tmp_path}: no live run is writing there") and \
        len(cp.stderr.splitlines()) == 1, cp.stderr


GRAPH_NODES = ("/segway_sim", "/fxts_controller", "/fxts_planner", "/fxts_recorder")


def test_topics_list_during_a_run_finds_it_and_is_complete_and_consistent(tmp_path: Path) -> None:
    out = tmp_path / "live"
    run = subprocess.Popen([PY, LAUNCH, "run", "--scenario", "paper1", "--out", out, "--duration", "600",
                            "--no-plots", "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, start_new_session=True)
    status = None
    try:
        deadline = time.monotonic() + 120
        head = ""
        while not (m := re.search(r"ROS domain id (\d+)", head)):  # the launcher's first lines say it
            assert run.poll() is None and time.monotonic() < deadline, run.communicate()
            head += run.stdout.readline()
        domain = int(m.group(1))
        status = RecorderWatch(name="test_recorder_status").connect(domain, env=ros_env(domain))
        # Running: the recorder has seen the plant's clock.
        assert status.wait_for(lambda st: st.clock_ns, max(1.0, deadline - time.monotonic())), run.communicate()
        # No --domain-id: the tool finds the run by its directory (the newest live run is another
        # test's, when tests run side by side).
        cp = subprocess.run([PY, LAUNCH, "topics", "list", "-v", "--run", out], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    finally:
        if status is not None:
            status.close()
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=120)
    stdout = head + stdout
    assert cp.returncode == 0, cp.stderr
    domain = re.search(r"ROS domain id (\d+)", stdout).group(1)
    assert re.match(rf"\[topics\] ROS domain {domain}: the live run of paper1 writing {out.resolve()} ",
                    cp.stderr), cp.stderr
    blocks = re.findall(r"^(/\S+) \[[^\]]+\]  publishers: (\d+)  subscribers: (\d+)\n((?:    .*\n)*)",
                        cp.stdout, re.M)
    topics = {name: (int(np_), int(ns), body.splitlines()) for name, np_, ns, body in blocks}
    for name, (n_pub, n_sub, lines) in topics.items():  # the counts are the lines listed
        assert sum(x.startswith("    pub ") for x in lines) == n_pub, (name, cp.stdout)
        assert sum(x.startswith("    sub ") for x in lines) == n_sub, (name, cp.stdout)
    for topic, node in (("/segway/state", "/segway_sim"), ("/segway/voltage", "/fxts_controller"),
                        ("/fxts/reference", "/fxts_planner"), ("/fxts/controller_status", "/fxts_controller"),
                        ("/clock", "/segway_sim")):
        assert f"    pub {node}: reliable, transient_local" in topics[topic][2], (topic, cp.stdout)
    rosout = "\n".join(topics["/rosout"][2])
    assert all(f"pub {n}:" in rosout for n in GRAPH_NODES), cp.stdout  # every node, the recorder included
    assert "unknown" not in cp.stdout and "not named" not in cp.stdout, cp.stdout
    assert "fxts_topics" not in cp.stdout  # the tool itself is not part of the graph it lists


def test_hz_says_what_it_lost_shows_the_periods_spread_and_keeps_to_its_duration(procs, domain_id) -> None:
    # Every 10th live state is left out by the publisher itself: lost, whatever the tool's speed.
    pub = procs.start([PY, HERE / "history_pub.py", "0", str(RATE), "10"], domain_id=domain_id)
    assert pub.stdout.readline().strip() == "live"
    t0 = time.monotonic()
    # Long enough for a window after a start-up that took 4 s at a load of 7.
    cp = _tool(domain_id, "hz", "/segway/state", "--duration", "10", "--domain-id", domain_id)
    took = time.monotonic() - t0
    assert cp.returncode == 0, cp.stderr
    periods = re.findall(r"^\tmin: ([\d.]+)ms max: ([\d.]+)ms std dev: ([\d.]+)ms  window: (\d+)$", cp.stdout, re.M)
    assert periods, cp.stdout
    lo, hi, _std, window = (float(x) for x in periods[-1])
    assert lo <= 1000 / RATE <= hi and window > 0.5 * RATE, cp.stdout  # 5 ms apart, with a gap of 10 ms
    lost = re.search(r"^\[hz\] lost (\d+) of (\d+) messages", cp.stdout, re.M)
    assert lost, cp.stdout
    n_lost, n_all = int(lost.group(1)), int(lost.group(2))
    assert abs(n_lost / n_all - 0.1) < 0.03, cp.stdout
    # --duration counts from the command's start (start-up and discovery included).
    assert took < 10 + 1.5, (took, cp.stdout)


def test_hz_with_a_short_duration_still_prints_a_rate(procs, domain_id) -> None:
    # Start-up and discovery took most of a short --duration: it printed its header and nothing.
    # Now a --duration that ends before the first once-a-second line prints what it received.
    pub = procs.start([PY, HERE / "history_pub.py", "0", str(RATE), "0"], domain_id=domain_id)
    assert pub.stdout.readline().strip() == "live"
    cp = _tool(domain_id, "hz", "/segway/state", "--duration", "6", "--domain-id", domain_id)
    assert cp.returncode == 0, cp.stderr
    rates = re.findall(r"^average rate: ([\d.]+) Hz   \((\d+) messages in ", cp.stdout, re.M)
    assert rates and 0.5 * RATE <= float(rates[-1][0]) <= 1.5 * RATE, cp.stdout


def test_echo_says_when_the_publisher_has_left_before_its_count(procs, domain_id) -> None:
    # It waited silently, with the run long gone, until killed.
    pub = procs.start([PY, HERE / "history_pub.py", "0", "20"], domain_id=domain_id)
    assert pub.stdout.readline().strip() == "live"
    echo = subprocess.Popen([PY, LAUNCH, "echo", "/segway/state", "--count", "100000", "--domain-id", str(domain_id)],
                            env=ros_env(domain_id), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert echo.stdout.readline().startswith("header:")  # it receives
        pub.send_signal(signal.SIGINT)
        out, err = echo.communicate(timeout=60)
    finally:
        if echo.poll() is None:
            echo.kill()
    assert echo.returncode == 1, err
    assert re.search(r"^launch.py echo: the publisher of /segway/state left the graph after \d+ of 100000 messages$",
                     err, re.M), err


def test_loss_counting_by_the_numbers_messages_carry() -> None:
    from fxts_msgs.msg import PlannerReference, SegwayState
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from fxts_bag.inspect_cli import Losses, _step_reader

    read = _step_reader(SegwayState)
    for frame in ("", "b", "base_link", "a_longer_frame_name"):
        m = SegwayState(step=123456789012)
        m.header.frame_id = frame
        assert read(serialize_message(m), {}) == (None, 123456789012), frame
    plan = PlannerReference(period=7, step=14000)
    assert _step_reader(PlannerReference)(serialize_message(plan), {}) == (None, 7)
    assert _step_reader(Clock)(b"", {"publication_sequence_number": 5, "publisher_gid": b"x"})[1] == 5
    losses = Losses()
    for n in (0, 1, 2, 5, 6, 6, 4, 10):  # 3, 4 then 7, 8, 9 missing; a repeat and a late one are no loss
        losses.add(None, n)
    assert (losses.received, losses.lost) == (8, 5)


def test_echo_shortens_long_arrays_unless_asked_and_picks_fields() -> None:
    import yaml
    from fxts_msgs.msg import PlannerReference

    from fxts_bag.inspect_cli import TRUNCATE_LENGTH, _yaml, field_path

    plan = PlannerReference(period=3, plan_z=[float(k) for k in range(44)], reason="x" * 40)
    plan.z_target = [1.0, 2.0, 3.0, 4.0]
    short = yaml.safe_load(_yaml(plan))
    assert short["plan_z"] == [float(k) for k in range(TRUNCATE_LENGTH)] + ["..."]  # as ros2 topic echo cuts
    assert short["reason"] == "x" * TRUNCATE_LENGTH + "..." and short["z_target"] == [1.0, 2.0, 3.0, 4.0]
    assert yaml.safe_load(_yaml(plan, length=None))["plan_z"] == [float(k) for k in range(44)]
    assert yaml.safe_load(_yaml(plan, field=field_path(PlannerReference, "z_target"))) == [1.0, 2.0, 3.0, 4.0]
    assert _yaml(plan, field=field_path(PlannerReference, "header.stamp.sec")) == "0"
    assert _yaml(plan, field=field_path(PlannerReference, "period")) == "3"
    with pytest.raises(ValueError, match=r"PlannerReference has no field 'z_targt' \(did you mean 'z_target'\?\)"):
        field_path(PlannerReference, "z_targt")
    with pytest.raises(ValueError, match=r"header.stamp has no field 'secs' \(did you mean 'sec'\?\)"):
        field_path(PlannerReference, "header.stamp.secs")


def test_echo_field_on_a_live_topic_and_an_unknown_field_is_exit_2(history_pub, domain_id) -> None:
    cp = _tool(domain_id, "echo", "/segway/state", "--field", "step", "--count", "2", "--timeout", "60",
               "--domain-id", domain_id)
    assert cp.returncode == 0, cp.stderr
    values = [line for line in cp.stdout.splitlines() if line != "---"]
    assert len(values) == 2 and all(v.isdigit() and int(v) >= STORED for v in values), cp.stdout
    bad = _tool(domain_id, "echo", "/segway/state", "--field", "stpe", "--timeout", "60", "--domain-id", domain_id)
    assert bad.returncode == 2, (bad.stdout, bad.stderr)
    assert bad.stderr.strip().splitlines()[-1].startswith(
        "launch.py echo: --field 'stpe': SegwayState has no field 'stpe' (did you mean 'step'?)"), bad.stderr


def test_param_list_get_describe_of_a_live_node(procs, domain_id) -> None:
    node = procs.start([PY, LAUNCH, "node", "fxts_controller", "--manual", "--domain-id", domain_id, "--ros-args",
                        "-p", "c:=1e-2", "-p", "d:=0.5"], domain_id=domain_id)
    first = node.stdout.readline()
    assert "waits unconfigured for a lifecycle manager" in first, first
    listed = _tool(domain_id, "param", "list", "fxts_controller", "--timeout", "60", "--domain-id", domain_id)
    assert listed.returncode == 0, listed.stderr
    names = [line.strip() for line in listed.stdout.splitlines()[1:]]
    assert listed.stdout.startswith("/fxts_controller:\n") and {"c", "d", "mode", "w_delta", "autostart"} <= set(names)
    got = _tool(domain_id, "param", "get", "/fxts_controller", "c", "--domain-id", domain_id)
    assert (got.returncode, got.stdout) == (0, "Double value is: 0.01\n"), got.stderr
    desc = _tool(domain_id, "param", "describe", "fxts_controller", "c", "--domain-id", domain_id)
    assert desc.returncode == 0, desc.stderr
    assert desc.stdout.splitlines()[:3] == ["Parameter name: c", "  Type: double",
                                            "  Description: Radius of C_i: the target set around z_i."], desc.stdout
    assert "    Additional constraints: read at configure" in desc.stdout
    typo = _tool(domain_id, "param", "get", "fxts_controller", "mdoe", "--domain-id", domain_id)
    assert typo.returncode == 2 and "has no parameter 'mdoe' (did you mean 'mode'?)" in typo.stderr, typo.stderr
    gone = _tool(domain_id, "param", "list", "fxts_controler", "--timeout", "3", "--domain-id", domain_id)
    assert gone.returncode == 1, gone.stderr
    assert "no node /fxts_controler" in gone.stderr and "did you mean /fxts_controller?" in gone.stderr, gone.stderr
