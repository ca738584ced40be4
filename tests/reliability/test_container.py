"""Faults of the composed graph, and outside tools that must never slow or stall its loop."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
from rel_support import HERE, PY, LauncherRun, bad_commands, bag_messages, free_domain_id, last_json

from fxts_bringup.processes import ros_env
from fxts_bag.repair import is_finalised

RAISE_AT = 1500  # faulty_components.RAISE_AT_STEP


def _steps(bag: Path, topic: str) -> list[int]:
    return sorted(int(m.step) for _t, _lt, m in bag_messages(bag, [topic]) if m.header.frame_id == "base_link")


def test_a_node_that_raises_in_the_container_is_named_and_the_bag_is_complete_to_the_fault(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    run = LauncherRun(tmp_path, "--duration", "0.4", "--quiet",
                      "--component", "fxts_controller=faulty_components:RaisingController", env=env)
    try:
        code = run.wait(120)
    finally:
        run.kill()
    assert code == 1, f"{run.stdout}\n{run.stderr}"
    fault = f"fxts_controller raised RuntimeError: injected fault at step {RAISE_AT}"
    assert fault in run.stderr
    s = run.summary()
    assert fault in s["aborted"]
    bag = tmp_path / "run.mcap"
    assert is_finalised(bag)
    # Complete up to the fault: every state the plant published (the one that made the
    # controller raise included), every command answered before it, every node's final counts.
    assert _steps(bag, "/segway/state") == list(range(RAISE_AT + 1))
    assert _steps(bag, "/segway/voltage") == list(range(RAISE_AT))
    assert s["nodes_final_diagnostics"] == ["/fxts_controller", "/fxts_planner", "/segway_sim"]
    assert s["messages_missing"] == {} and s["messages_extra"] == {}
    assert bad_commands(bag)[2] == []
    assert "Traceback" in (tmp_path / "logs" / "fxts_container.log").read_text()


def _clock_gaps_s(bag: Path) -> float:
    times = np.array(sorted(lt for _t, lt, _m in bag_messages(bag, ["/clock"])), dtype=np.int64)
    return float(np.diff(times).max()) / 1e9


def test_a_slow_reliable_subscriber_joining_mid_run_neither_slows_nor_stalls_the_loop(tmp_path: Path) -> None:
    # Long enough that the tool, started ahead and told to join once the loop runs, subscribes
    # and is discovered (a second or two on a loaded machine) while the loop still runs: 5 s at
    # about real time.
    duration = "5.0"
    alone = LauncherRun(tmp_path / "alone", "--duration", duration, "--quiet")
    try:
        assert alone.wait(180) == 0, f"{alone.stdout}\n{alone.stderr}"
    finally:
        alone.kill()
    domain = free_domain_id()
    # The tool is started first and joins when told: its Python start-up (seconds on a loaded
    # machine, once longer than the run) is not what joins mid-run.
    sub = subprocess.Popen([PY, str(HERE / "slow_subscriber.py"), "120", "--on-go"], env=ros_env(domain),
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run = None
    try:
        assert sub.stdout.readline().strip() == "ready"
        run = LauncherRun(tmp_path / "watched", "--duration", duration, "--quiet", "--domain-id", str(domain))
        run.wait_sim(0.3)
        sub.stdin.write("go\n")
        sub.stdin.flush()
        assert sub.stdout.readline().strip() == "subscribed"
        code = run.wait(180)
        sub.send_signal(2)
        got = last_json(sub.communicate(timeout=30)[0])
    finally:
        if run is not None:
            run.kill()
        if sub.poll() is None:
            sub.kill()
    assert code == 0, f"{run.stdout}\n{run.stderr}"
    s, base = run.summary(), alone.summary()
    # It got some of the stream while it was there, and lost only its own copies.
    assert 0 < got["states"] < s["messages_published"]["/segway/state"], got
    # The bag is exactly what the nodes used, as without it.
    assert s["messages_missing"] == {} and s["messages_extra"] == {}
    # About 1 Hz of wall time, log lines, and the tool's own parameter event (the recorder records
    # it when it has discovered the tool's publisher in time; seen once in a local run).
    timed = ("/diagnostics", "/rosout", "/parameter_events")
    assert {t: n for t, n in s["messages_recorded"].items() if t not in timed} == {
        t: n for t, n in base["messages_recorded"].items() if t not in timed}
    assert s["steps"] == base["steps"] == 50_000
    # No stall, and no pace but its own. A writer waiting for the tool (it takes one message in
    # 20 ms, KEEP_ALL) would stall for as long as the tool lives, seconds, or run at the tool's 50
    # messages a second, a few thousandths of its speed; the scheduler of a loaded machine alone
    # left a gap of 0.55 s once. How much slower the loop runs with the tool attached is a
    # measurement, made side by side in the benchmark (bench.bench_tools): between two runs made
    # a minute apart, while the other test worker runs whatever it runs, the ratio is noise (0.34
    # once in CI; 0.55, 0.73 and 0.92 in three repeats of the benchmark on a quiet machine). The
    # deep history that once made the loop four times slower is held to its bound by the
    # container (test_composition_qos).
    assert _clock_gaps_s(tmp_path / "watched" / "run.mcap") < 2.0
    assert s["exchanges_per_s"] > 0.05 * base["exchanges_per_s"], (s["exchanges_per_s"], base["exchanges_per_s"])
