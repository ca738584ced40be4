"""Helpers of the reliability tests: a launcher run watched line by line, its children, the bag."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from fxts_bringup.processes import ros_env
from fxts_bringup.recorder_watch import RecorderState, RecorderWatch
from fxts_ros.domain import reserve_domain_id

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
PY = sys.executable
LAUNCH = ROOT / "launch.py"
U_MAX = 25.0
NODES = ("segway_sim", "fxts_planner", "fxts_controller", "fxts_recorder")


def last_json(output: str) -> dict:
    """The last line of a helper process's output that is a JSON object: its report. Its standard
    error goes to the same pipe, and a line rclpy logs as it shuts down can come after the report."""
    for line in reversed(output.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError(f"no JSON report in the output:\n{output}")


def free_domain_id() -> int:
    """A domain id nobody holds now (in 215..232: away from the ids 1..101 that runs and fixtures
    pick for themselves, with DDS ports above Linux's ephemeral range). The id is free when looked
    at, not held: each pytest-xdist worker looks in a range of its own, so that two workers do not
    both pick the same free id before either run has taken it."""
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    ids = [d for d in range(215, 233) if (d - 215) % workers == worker % workers]
    for d in ids:
        try:
            with reserve_domain_id(d):
                return d
        except RuntimeError:
            continue
    raise RuntimeError(f"no free domain id in {ids}")


class LauncherRun:
    """``launch.py run`` in its own session; stdout lines kept with their arrival time."""

    def __init__(self, out: Path, *args: str, env: dict[str, str] | None = None) -> None:
        self.out = out
        argv = [PY, str(LAUNCH), "run", "--scenario", "paper1", "--out", str(out), "--no-plots", *args]
        self.proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True, env=env)
        self.lines: list[tuple[float, str]] = []
        self.stderr = ""
        self._status: RecorderWatch | None = None
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()
        self._e = threading.Thread(target=self._read_err, daemon=True)
        self._e.start()

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def _read_err(self) -> None:
        self.stderr = self.proc.stderr.read()  # type: ignore[union-attr]

    @property
    def stdout(self) -> str:
        return "\n".join(line for _t, line in self.lines)

    def domain_id(self) -> int:
        m = re.search(r"ROS domain id (\d+)", self.stdout)
        assert m, self.stdout
        return int(m.group(1))

    def recorder_status(self) -> RecorderState | None:
        """The recorder's newest status (``fxts/recorder_status`` on the run's domain), once the
        launcher has said which domain that is."""
        if self._status is None:
            if not re.search(r"ROS domain id (\d+)", self.stdout):
                return None
            domain = self.domain_id()
            self._status = RecorderWatch(name="test_recorder_status").connect(domain, env=ros_env(domain))
        return self._status.latest()

    def sim_time(self) -> float:
        st = self.recorder_status()
        return (st.clock_ns or 0) / 1e9 if st is not None else 0.0

    def wait_sim(self, t: float, timeout_s: float = 300.0) -> None:
        """Until the recorder reports simulated time ``t``. What ends a run that makes no progress
        is the launcher's own bounds (each lifecycle transition 30 s, each start gate its timeout):
        the run ending early fails the wait at once. ``timeout_s`` is only a net for a launcher
        that hangs; an isolated run's start took more than 60 s at a load of 7 (two CPU burners
        beside the suite), where it takes 16-19 s on a quiet machine."""
        deadline = time.monotonic() + timeout_s
        while self.sim_time() < t:
            assert self.proc.poll() is None, f"the run ended early:\n{self.stdout}\n{self.stderr}"
            assert time.monotonic() < deadline, f"sim time {t} not reached:\n{self.stdout}"
            time.sleep(0.02)

    def children(self) -> dict[str, int]:
        """``{node name: pid}`` of the launcher's children (a container's pid for each node it hosts)."""
        out: dict[str, int] = {}
        for tid in os.listdir(f"/proc/{self.proc.pid}/task"):
            try:
                pids = Path(f"/proc/{self.proc.pid}/task/{tid}/children").read_text().split()
            except OSError:
                continue
            for pid in pids:
                try:
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                if any(part.endswith(b"/fxts_container") for part in cmd[:2]):
                    hosted = [a.decode().split("=", 1)[0] for a in cmd[2:cmd.index(b"--ros-args")]]
                    out.update({name: int(pid) for name in hosted if name in NODES})
                    continue
                for name in NODES:
                    if any(part.endswith(f"/{name}".encode()) for part in cmd[:2]):
                        out[name] = int(pid)
        return out

    def wait(self, timeout_s: float = 90.0) -> int:
        code = self.proc.wait(timeout=timeout_s)
        self._t.join(5)
        self._e.join(5)
        return code

    def line_time(self, needle: str) -> float | None:
        return next((t for t, line in self.lines if needle in line), None)

    def summary(self) -> dict:
        return json.loads((self.out / "summary.json").read_text())

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        if self._status is not None:
            self._status.close()


def bag_messages(path: Path, topics: list[str] | None = None):
    """``(topic, log_time, decoded message)`` of every message (mcap_ros2: the bag must be finalised)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, msg in reader.iter_decoded_messages(topics=topics, log_time_order=False):
            yield channel.topic, message.log_time, msg


def bad_commands(path: Path) -> tuple[int, int, list]:
    """``(graph commands, foreign commands, bad graph commands)`` of the VoltageCommands in a bag.

    Commands whose frame_id is ``injector`` were published by the tests' outside node; every other
    one is the controller's and must be finite and within u_max.
    """
    graph = foreign = 0
    bad = []
    for _t, _lt, m in bag_messages(path, ["/segway/voltage"]):
        if m.header.frame_id == "injector":
            foreign += 1
            continue
        graph += 1
        if not (math.isfinite(m.u) and abs(m.u) <= U_MAX * (1 + 1e-9)):
            bad.append((m.step, m.u))
    return graph, foreign, bad
