"""Fixtures of the launcher tests: a reserved ROS domain per test, children killed on failure."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from fxts_ros.workspace import node_executable

from fxts_bringup.processes import ros_env
from fxts_bringup.recorder_watch import RecorderWatch
from fxts_ros.domain import reserve_domain_id

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
LAUNCH = ROOT / "launch.py"
HERE = Path(__file__).resolve().parent


@pytest.fixture
def domain_id() -> Iterator[int]:
    with reserve_domain_id() as d:
        yield d


class Procs:
    """Processes started by a test; every one still alive is killed at the end."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, argv: list[str], *, domain_id: int, **kw) -> subprocess.Popen:
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        p = subprocess.Popen([str(a) for a in argv], env=ros_env(domain_id), text=True,
                             start_new_session=True, **kw)
        self.procs.append(p)
        return p

    def kill_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def procs() -> Iterator[Procs]:
    p = Procs()
    try:
        yield p
    finally:
        p.kill_all()


def recorder_argv(out: Path) -> list[str]:
    return [node_executable("fxts_bag", "fxts_recorder"), "--ros-args", "-p", f"out:={out}"]


@pytest.fixture
def recorder_status(domain_id: int) -> Iterator[RecorderWatch]:
    """The status of the recorder on the test's domain (``fxts/recorder_status``)."""
    watch = RecorderWatch(name="test_recorder_status").connect(domain_id, env=ros_env(domain_id))
    try:
        yield watch
    finally:
        watch.close()
