"""Shared fixtures: an isolated ROS domain per test, and node processes that always get killed."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from fxts_ros.domain import discovery_env, reserve_domain_id

ROOT = Path(__file__).resolve().parents[1]

# The test process's own rclpy contexts (the in-process tests) discover on this machine only, as
# every run does; rcl reads this at each init.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


from fxts_ros.workspace import ament_env, node_executable  # noqa: E402,F401  (re-exported for tests)


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS domain id held for this test (for an rclpy context in the test's own process): no
    other test, worker or run takes it while the test runs."""
    with reserve_domain_id() as domain_id:
        yield domain_id


@pytest.fixture
def ros_env() -> Iterator[dict[str, str]]:
    """Environment of a fresh, localhost-only ROS domain reserved for this test."""
    with reserve_domain_id() as domain_id:
        env = discovery_env(domain_id, ament_env())
        env["PYTHONUNBUFFERED"] = "1"
        yield env


class Processes:
    """Processes started by a test; whatever is still running at the end is killed."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, *cmd: str | os.PathLike[str], **kwargs: object) -> subprocess.Popen[str]:
        proc = subprocess.Popen(
            [str(c) for c in cmd],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            **kwargs,  # type: ignore[arg-type]
        )
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
            if proc.stdout:
                proc.stdout.close()


@pytest.fixture
def processes(ros_env: dict[str, str]) -> Iterator[Processes]:
    """Start processes on the test's own ROS domain; all are killed at teardown."""
    procs = Processes(ros_env)
    try:
        yield procs
    finally:
        procs.close()
