"""Faults: a killed node, recorder or launcher, SIGINT/SIGTERM, a stalled planner or controller.

What is checked is the launcher's reaction, what the MCAP holds afterwards and that nothing
published and delivered was lost. Faults of the whole run are tried in both compositions (one
container, the default; one process per node, ``--isolated``); faults of one node's process
(killed, stopped) exist only where that node has a process of its own. The composed graph runs
about ten times faster, so its runs are longer in simulated time to leave room for the fault.
"""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rel_support import LAUNCH, PY, ROOT, LauncherRun, bad_commands, bag_messages
from rosbags.highlevel import AnyReader

from fxts_bag.repair import is_finalised, repair

SURVIVOR_TOPICS = {"fxts_controller": ("/segway/state", "/clock", "/fxts/reference"),
                   "fxts_recorder": ()}
# composition -> (launcher options, simulated seconds of a run that a fault interrupts)
COMPOSITIONS = {"composed": ((), 6.0), "isolated": (("--isolated",), 0.4)}
ISOLATED = COMPOSITIONS["isolated"][0]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead for our purposes
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _steps(bag: Path, topic: str) -> list[int]:
    return sorted(int(m.step) for _t, _lt, m in bag_messages(bag, [topic]) if m.header.frame_id == "base_link")


@pytest.fixture(scope="module", params=list(COMPOSITIONS))
def interrupted(request, tmp_path_factory):
    """SIGINT to a launcher started with a leaky environment; the children's environment kept."""
    options, duration = COMPOSITIONS[request.param]
    out = tmp_path_factory.mktemp(f"sigint_{request.param}")
    env = dict(os.environ, ROS_DOMAIN_ID="0", ROS_STATIC_PEERS="192.0.2.1", ROS_LOCALHOST_ONLY="1",
               ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    run = LauncherRun(out, "--duration", str(duration), *options, env=env)
    try:
        run.wait_sim(0.1)
        envs = {}
        for name, pid in run.children().items():
            raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            envs[name] = dict(kv.decode().split("=", 1) for kv in raw if b"=" in kv)
        t_sig = time.monotonic()
        run.proc.send_signal(signal.SIGINT)
        code = run.wait(60)
        return run, code, envs, time.monotonic() - t_sig, duration
    finally:
        run.kill()


def test_sigint_to_the_launcher_stops_cleanly_and_keeps_everything(interrupted) -> None:
    run, code, _envs, stop_s, duration = interrupted
    assert code == 130, f"{run.stdout}\n{run.stderr}"
    assert "interrupted" in run.stderr
    bag = run.out / "run.mcap"
    assert is_finalised(bag)
    s = run.summary()
    assert s["aborted"] == "interrupted"
    assert 0.1 <= s["sim_time_s"] < duration
    # Every node stopped cleanly (final diagnostics) and every message it published is in the bag.
    assert s["nodes_final_diagnostics"] == ["/fxts_controller", "/fxts_planner", "/segway_sim"]
    assert s["messages_missing"] == {} and s["messages_extra"] == {}
    assert _steps(bag, "/segway/state") == list(range(s["steps"] + 1))
    assert bad_commands(bag)[2] == []
    assert stop_s < 30


def test_sigterm_to_the_launcher_is_an_interruption_like_sigint(tmp_path: Path) -> None:
    duration = COMPOSITIONS["composed"][1]
    run = LauncherRun(tmp_path, "--duration", str(duration))
    try:
        run.wait_sim(0.05)
        run.proc.send_signal(signal.SIGTERM)
        code = run.wait(120)
    finally:
        run.kill()
    assert code == 130, f"{run.stdout}\n{run.stderr}"
    assert run.line_time("stopping the run: interrupted (SIGINT/SIGTERM)") is not None, run.stdout
    s = run.summary()
    assert s["aborted"] == "interrupted"
    assert is_finalised(tmp_path / "run.mcap")
    assert 0.05 <= s["sim_time_s"] < duration
    assert s["nodes_final_diagnostics"] == ["/fxts_controller", "/fxts_planner", "/segway_sim"]
    assert s["messages_missing"] == {}


def test_children_run_isolated_on_localhost(interrupted) -> None:
    run, _code, envs, _, _ = interrupted
    assert set(envs) == {"segway_sim", "fxts_planner", "fxts_controller", "fxts_recorder"}
    for name, env in envs.items():
        assert env["ROS_DOMAIN_ID"] == str(run.domain_id()) != "0", name
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST", name
        assert "ROS_STATIC_PEERS" not in env and "ROS_LOCALHOST_ONLY" not in env, name


IN_FLIGHT_MAX = 50  # commands a SIGKILLed controller may still have had in flight to the recorder


def test_sigkill_of_the_controller_is_noticed_before_the_plant_times_out_and_the_rest_is_kept(tmp_path: Path) -> None:
    run = LauncherRun(tmp_path, "--duration", "0.4", *ISOLATED)
    try:
        run.wait_sim(0.08)
        pid = run.children()["fxts_controller"]
        os.kill(pid, signal.SIGKILL)
        t_kill = time.monotonic()
        code = run.wait(60)
    finally:
        run.kill()
    assert code == 1
    noticed = run.line_time("stopping the run: fxts_controller exited with code -9")
    assert noticed is not None, run.stdout
    # The launcher stopped the run for the kill, before the plant, left without commands, timed
    # out by itself (its 10 s command timeout): the plant got SIGINT and never logged the timeout.
    assert "no valid command" not in (tmp_path / "logs" / "segway_sim.log").read_text()
    assert noticed - t_kill < 10.0  # a safety net only; the ordering above is the check
    bag = tmp_path / "run.mcap"
    assert is_finalised(bag)
    s = run.summary()
    assert "fxts_controller exited with code -9" in s["aborted"]
    assert s["nodes_final_diagnostics"] == ["/fxts_planner", "/segway_sim"]
    for topic in SURVIVOR_TOPICS["fxts_controller"]:
        assert s["messages_recorded"][topic] == s["messages_published"][topic], topic
    # The killed controller: every command the plant applied (steps 0..last-1) was kept, except
    # those still in flight to the recorder when the process died (DDS delivers to each reader on
    # its own; what the killed writer had not yet handed to the recorder is gone with it). Those
    # can only be the last few.
    states = _steps(bag, "/segway/state")
    assert states == list(range(s["steps"] + 1))
    cmds = _steps(bag, "/segway/voltage")
    lost = sorted(set(range(s["steps"])) - set(cmds))
    assert all(k >= s["steps"] - IN_FLIGHT_MAX for k in lost), lost
    assert cmds == sorted(set(cmds)) and bad_commands(bag)[2] == []


def test_stalled_planner_goes_stale_and_a_stalled_controller_times_the_plant_out(tmp_path: Path) -> None:
    # The plant's command timeout must outlast the controller's wait for the stalled planner's plan
    # (0.5 s) with room for a loaded machine: at load 7 a 1.0 s timeout ran out first (the plant
    # gave up on step 2000 while the controller was still waiting to answer it STALE).
    run = LauncherRun(tmp_path, "--duration", "0.45", "--set", "fxts_controller.reference_timeout_s=0.5",
                      "--set", "segway_sim.command_timeout_s=2.5", *ISOLATED)
    try:
        run.wait_sim(0.05)
        kids = run.children()
        os.kill(kids["fxts_planner"], signal.SIGSTOP)
        run.wait_sim(0.22)  # past the boundary at 0.2 s: the controller waited 0.5 s, then STALE
        os.kill(kids["fxts_controller"], signal.SIGSTOP)
        t_stop = time.monotonic()
        code = run.wait(60)
    finally:
        run.kill()
    assert code == 1
    noticed = run.line_time("stopping the run: segway_sim exited with code 1")
    assert noticed is not None, run.stdout
    # command_timeout_s = 2.5 s, then the plant's final acknowledgements wait (2 s) for the stopped
    # controller before it exits; the launcher notices that exit within its 0.05 s poll.
    assert 2.5 <= noticed - t_stop < 10.0  # < the 10 s default command timeout
    s = run.summary()
    assert "no valid command for step" in s["aborted"] and "within 2.5 s" in s["aborted"]
    # The first plan may take longer than reference_timeout_s (the planner's start-up on a loaded
    # machine): it has the start gate's timeout, so no state was answered without a plan.
    assert s["controller_status_counts"].get("no_reference", 0) == 0, s["controller_status_counts"]
    assert s["controller_status_counts"].get("stale_reference", 0) > 0
    stale = [int(m.step) for _t, _lt, m in bag_messages(tmp_path / "run.mcap", ["/fxts/controller_status"])
             if m.qp_status == 3]
    assert min(stale) == 2000  # the boundary state of t = 0.2 s
    # "Holds the last target with u_m = 0": every stale answer uses the plan of period 0, its
    # target, and no feed-forward (the command's u_m too).
    bag = tmp_path / "run.mcap"
    refs = {int(m.period): m for _t, _lt, m in bag_messages(bag, ["/fxts/reference"])}
    z = list(refs[0].z_target)
    x = {int(m.step): (m.p, m.v, m.theta, m.omega) for _t, _lt, m in bag_messages(bag, ["/segway/state"])
         if m.header.frame_id == "base_link"}
    stale_msgs = [m for _t, _lt, m in bag_messages(bag, ["/fxts/controller_status"]) if m.qp_status == 3]
    for m in stale_msgs:
        assert m.period == 0 and m.u_m == 0.0, (m.step, m.period, m.u_m)
        assert m.dist_to_target == pytest.approx(math.dist(x[int(m.step)], z), rel=1e-12), m.step
    stale_cmds = [m for _t, _lt, m in bag_messages(bag, ["/segway/voltage"]) if int(m.step) in set(stale)]
    assert stale_cmds and all(m.u_m == 0.0 for m in stale_cmds)
    # The stopped nodes got SIGCONT and stopped cleanly: their final counts match the bag.
    assert s["nodes_final_diagnostics"] == ["/fxts_controller", "/fxts_planner", "/segway_sim"]
    assert s["messages_missing"] == {}
    assert bad_commands(tmp_path / "run.mcap")[2] == []
    assert "no valid command for step" in (tmp_path / "logs" / "segway_sim.log").read_text()


def _max_chunk_messages(path: Path) -> int:
    """Most messages in one complete chunk of a (possibly truncated) MCAP."""
    most = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    most = max(most, sum(isinstance(r, Message) for r in breakup_chunk(record)))
        except Exception:  # noqa: BLE001 - the truncation ends the stream
            pass
    return most


@pytest.mark.parametrize("composition", list(COMPOSITIONS))
def test_sigkill_of_the_recorder_is_repaired_and_summarised(tmp_path: Path, composition: str) -> None:
    """Composed, the recorder's process is the container: everything dies with it."""
    options, _ = COMPOSITIONS[composition]
    process = "fxts_container" if composition == "composed" else "fxts_recorder"
    # A long duration: the run can only end early if the launcher noticed the kill.
    duration = 6.0 if composition == "composed" else 2.0
    run = LauncherRun(tmp_path, "--duration", str(duration), *options)
    try:
        # 3,000 states recorded: more than a chunk (about 1,000 states) beyond the 1,000 kept below.
        # (At 0.15 s, 1,500 states, the loss bound itself allowed fewer: 929 were recovered once.)
        run.wait_sim(0.3)
        # What the recorder had written by now (its status): a lower bound of what it holds when
        # it dies a moment later.
        written = run.recorder_status().messages
        os.kill(run.children()["fxts_recorder"], signal.SIGKILL)
        t_kill = time.monotonic()
        code = run.wait(120)
    finally:
        run.kill()
    assert code == 1
    noticed = run.line_time(f"stopping the run: {process} exited with code -9")
    assert noticed is not None, run.stdout
    # Noticed while the run was going: the plant was stopped (SIGINT, or killed with the
    # container) long before its duration.
    plant_log = tmp_path / "logs" / ("fxts_container.log" if composition == "composed" else "segway_sim.log")
    assert "finished after" not in plant_log.read_text()
    assert noticed - t_kill < 10.0  # a safety net only
    assert "repaired" in run.stdout
    bag = tmp_path / "run.mcap"
    assert is_finalised(bag) and (tmp_path / "run.mcap.damaged").is_file()
    s = run.summary()
    assert f"{process} exited with code -9" in s["aborted"]
    # What was recovered is a gap-free prefix of the plant's states (whole chunks only).
    states = _steps(bag, "/segway/state")
    assert len(states) > 1000 and states == list(range(len(states)))
    # The loss bound (docs/reliability.md): the writer streams the chunk it fills as zstd
    # compresses it, so of what the recorder had written before the kill about the block zstd
    # was filling (128 KiB of records) and the file buffer (8 KiB) are missing, and always less
    # than a chunk.
    recovered = sum(s["messages_recorded"].values())
    per_chunk = _max_chunk_messages(tmp_path / "run.mcap.damaged")
    assert 0 < per_chunk <= 4000, per_chunk  # 256 KiB chunks: about 2,500 messages
    with open(bag, "rb") as f:
        sizes = [len(m.data) + 31 for _s, _c, m in make_reader(f).iter_messages(log_time_order=False)]
    in_memory = (136 << 10) // (sum(sizes) // len(sizes))  # messages of average size in 136 KiB
    # (An estimate, not a bound: 1,493 and 1,701 against 1,465 were missing on a loaded machine.)
    assert in_memory < per_chunk and written - recovered < per_chunk, (written, recovered, in_memory, per_chunk)


@pytest.mark.parametrize("composition", list(COMPOSITIONS))
def test_sigkill_of_the_launcher_children_finalise_and_repair_writes_the_summary(
    tmp_path: Path, composition: str
) -> None:
    options, duration = COMPOSITIONS[composition]
    run = LauncherRun(tmp_path, "--duration", str(duration), *options)
    try:
        run.wait_sim(0.1)
        kids = run.children()
        os.kill(run.proc.pid, signal.SIGKILL)
        run.wait(10)
        deadline = time.monotonic() + 20
        while any(_alive(p) for p in kids.values()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in kids.values()), "children outlived the launcher"
    finally:
        run.kill()
        for p in kids.values():
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    bag = tmp_path / "run.mcap"
    assert is_finalised(bag), "the recorder (SIGTERM by PDEATHSIG) did not finalise"
    assert not (tmp_path / "summary.json").exists()
    cp = subprocess.run([PY, str(LAUNCH), "repair", str(bag)], cwd=ROOT, capture_output=True, text=True,
                        timeout=60)
    assert cp.returncode == 0, cp.stderr
    assert "already a finalised MCAP" in cp.stdout
    s = run.summary()
    assert "did not finish" in s["aborted"]
    assert s["nodes_final_diagnostics"] == ["/fxts_controller", "/fxts_planner", "/segway_sim"]
    assert s["messages_missing"] == {}
    assert _steps(bag, "/segway/state") == list(range(s["steps"] + 1))


def _chunk_message_counts(path: Path) -> list[tuple[int, int]]:
    """``(end offset, messages)`` of each chunk of a finalised MCAP, from its chunk index."""
    out = []
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset)
            chunk = next(StreamReader(f, skip_magic=True, emit_chunks=True).records)
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            out.append((ci.chunk_start_offset + ci.chunk_length, n))
    return out


def _raw_messages(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(f).iter_messages(log_time_order=False)]


def test_repair_of_a_real_bag_truncated_at_arbitrary_bytes(interrupted, tmp_path: Path) -> None:
    run = interrupted[0]
    original = run.out / "run.mcap"
    data = original.read_bytes()
    chunks = _chunk_message_counts(original)
    assert len(chunks) >= 2
    every = _raw_messages(original)
    rng = random.Random(8)
    cuts = sorted(rng.randrange(200, len(data)) for _ in range(5)) + [len(data) - 1]
    for cut in cuts:
        damaged, fixed = tmp_path / f"cut{cut}.mcap", tmp_path / f"fixed{cut}.mcap"
        damaged.write_bytes(data[:cut])
        assert not is_finalised(damaged)
        result = repair(damaged, fixed)
        assert is_finalised(fixed), cut
        expected = sum(n for end, n in chunks if end <= cut)
        got = _raw_messages(fixed)
        assert len(got) == result.messages == expected, cut
        assert got == every[: len(got)], cut  # the same messages, bytes and times, in order
        with AnyReader([fixed]) as reader:  # the second reader (rosbags) opens it too
            assert sum(1 for _ in reader.messages()) == expected
    cp = subprocess.run([PY, str(LAUNCH), "repair", str(tmp_path / "head.mcap")], cwd=ROOT,
                        capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2  # no such file
    (tmp_path / "head.mcap").write_bytes(data[:12])
    cp = subprocess.run([PY, str(LAUNCH), "repair", str(tmp_path / "head.mcap")], cwd=ROOT,
                        capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2 and "not a readable MCAP" in cp.stderr  # invalid input, as replay says
    assert (tmp_path / "head.mcap").read_bytes() == data[:12]  # left as it was
