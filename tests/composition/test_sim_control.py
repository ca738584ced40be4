"""Simulation control: an outside client pauses, repositions, resumes and resets the plant of a running
graph through its services (``std_srvs/srv/Trigger``, ``fxts_msgs/srv/Reposition``), as ``ros2 service
call`` would; the bag and the summary show where the state was moved."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from fxts_analysis.summary import load_run
from fxts_bringup.lifecycle_manager import LifecycleManager
from fxts_msgs.srv import Reposition
from fxts_ros import qos
from fxts_ros.domain import discovery_env
from fxts_ros.workspace import ament_env
from mcap_ros2.reader import read_ros2_messages
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[2]
DURATION = 3.0  # long enough for the client to act while the graph runs (about real time, composed)
STEPS = 30_000
N = 2000  # steps per period of paper1
X_MOVED = [0.5, 0.0, 0.05, 0.0]
X0 = [-1.0, 0.0, 0.1, 0.3]


class Run:
    """``launch.py run`` with its stdout lines kept as they come."""

    def __init__(self, out: Path) -> None:
        argv = [sys.executable, str(ROOT / "launch.py"), "run", "--scenario", "paper1", "--duration", str(DURATION),
                "--out", str(out), "--no-plots", "--timeout", "150"]
        self.proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.lines.append(line.rstrip("\n"))

    def wait_line(self, pattern: str, timeout_s: float) -> re.Match[str]:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for line in list(self.lines):
                if (m := re.search(pattern, line)) is not None:
                    return m
            assert self.proc.poll() is None, "\n".join(self.lines)
            time.sleep(0.05)
        raise AssertionError(f"no line matching {pattern!r}:\n" + "\n".join(self.lines))


def _call(m: LifecycleManager, srv: Any, name: str, request: Any) -> tuple[bool, str]:
    cli = m.node.create_client(srv, f"/segway_sim/{name}")
    assert cli.wait_for_service(timeout_sec=30.0), name
    future = cli.call_async(request)
    assert m.spin_until(future.done, 20.0), f"{name} did not answer"
    return future.result().success, future.result().message


def _step(message: str) -> int:
    return int(re.search(r"state (\d+)", message).group(1))  # type: ignore[union-attr]


def test_an_outside_client_pauses_repositions_resumes_and_resets_the_plant(tmp_path: Path) -> None:
    run = Run(tmp_path / "run")
    try:
        domain = int(run.wait_line(r"ROS domain id (\d+)", 60.0).group(1))
        m = LifecycleManager(domain, env=discovery_env(domain, ament_env()))
        try:
            run.wait_line(r"configured and active", 90.0)
            # The plant has published its first state (its start gate is open): /clock has a message.
            ticks: list[Clock] = []
            m.node.create_subscription(Clock, "/clock", ticks.append, qos.STREAM_SUB)
            assert m.spin_until(lambda: bool(ticks), 30.0), "no /clock from the plant"
            assert _call(m, Trigger, "resume", Trigger.Request()) == (False, "not paused")
            ok, paused_msg = _call(m, Trigger, "pause", Trigger.Request())
            assert ok, paused_msg
            assert _call(m, Trigger, "pause", Trigger.Request()) == (False, "already paused")
            paused_at = _step(paused_msg)
            time.sleep(1.0)  # lockstep: the plant stops stepping, the controller and planner wait
            ok, moved_msg = _call(m, Reposition, "reposition", Reposition.Request(x=X_MOVED))
            assert ok, moved_msg
            # Not a step was taken while paused: the next state is the one after the pause's.
            moved_at = _step(moved_msg)
            assert moved_at == paused_at + 1
            bad = _call(m, Reposition, "reposition", Reposition.Request(x=[float("nan"), 0.0, 0.0, 0.0]))
            assert bad == (False, "x must be 4 finite numbers below 1e+06 in magnitude (got [nan, 0.0, 0.0, 0.0])")
            ok, resumed_msg = _call(m, Trigger, "resume", Trigger.Request())
            assert ok and _step(resumed_msg) == paused_at, resumed_msg
            time.sleep(0.3)
            ok, reset_msg = _call(m, Trigger, "reset", Trigger.Request())
            assert ok, reset_msg
            reset_at = _step(reset_msg)
        finally:
            m.close()
        assert run.proc.wait(timeout=150) == 0, "\n".join(run.lines)
    finally:
        if run.proc.poll() is None:
            run.proc.kill()
            run.proc.wait()
    assert moved_at < reset_at < STEPS  # the reset came while the run went on

    # The bag: every state once, the moved ones as asked, and each move on segway/reposition.
    bag = tmp_path / "run" / "run.mcap"
    rec = load_run(bag)
    order = np.argsort(rec.state_step, kind="stable")
    steps, x = rec.state_step[order], rec.x[order]
    assert np.array_equal(steps, np.arange(STEPS + 1))
    assert list(x[moved_at]) == X_MOVED
    assert list(x[reset_at]) == X0
    moves = [(int(msg.ros_msg.step), [msg.ros_msg.p, msg.ros_msg.v, msg.ros_msg.theta, msg.ros_msg.omega])
             for msg in read_ros2_messages(str(bag), topics=["/segway/reposition"])]
    assert moves == [(moved_at, X_MOVED), (reset_at, X0)]

    # The summary: the run's repositions, and each in the period it ends (period i: states (i-1)n+1 .. in).
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["repositions"] == [moved_at, reset_at]
    assert summary["messages_missing"] == {}
    assert summary["messages_recorded"]["/segway/reposition"] == 2
    for p in summary["periods"]:
        want = [k for k in (moved_at, reset_at) if (p["i"] - 1) * N < k <= p["i"] * N]
        assert p["repositions"] == want, p["i"]
    assert sum(len(p["repositions"]) for p in summary["periods"]) == 2
