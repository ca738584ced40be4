"""Child processes of the launcher: the nodes' entry points on one isolated ROS domain.

Each child gets ``PR_SET_PDEATHSIG`` (it receives SIGTERM when the launcher dies, even by
SIGKILL), its own session (a Ctrl-C at the terminal reaches only the launcher, which then stops
the graph in order), and its output in ``DIR/logs/<name>.log``.
"""

from __future__ import annotations

import ctypes
import signal
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path

from fxts_ros.domain import discovery_env
from fxts_ros.workspace import ament_env

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def ros_env(domain_id: int, *, discovery: str = "localhost", peers: Sequence[str] = ()) -> dict[str, str]:
    """Environment of a node on ``domain_id``: localhost discovery (and the hosts ``peers``, see
    :func:`fxts_ros.domain.discovery_env`), our prefix for ament_index."""
    env = discovery_env(domain_id, ament_env(), discovery=discovery, peers=peers)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


class Child:
    """One node process; ``stop()`` sends SIGINT and escalates only after ``timeout_s``."""

    def __init__(self, name: str, argv: Sequence[str], *, env: dict[str, str], log_dir: Path) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        log_dir.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            list(argv), env=env, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            preexec_fn=_die_with_parent, start_new_session=True,
        )
        self.killed = False

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def signal(self, sig: int = signal.SIGINT) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float) -> int:
        """SIGINT, wait; then SIGTERM, SIGKILL. Returns the exit code.

        A stopped child (SIGSTOP, a debugger) cannot act on SIGINT, so it gets SIGCONT first.
        """
        self.signal(signal.SIGCONT)
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            if sig != signal.SIGINT:
                self.killed = True
            self.signal(sig)
            self.wait(wait_s)
        return self.proc.wait()

    def tail(self, lines: int = 5) -> str:
        try:
            text = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._log.close()


class Group:
    """Children started in order, all killed on exit from the ``with`` block if still alive."""

    def __init__(self) -> None:
        self.children: list[Child] = []

    def start(self, name: str, argv: Sequence[str], *, env: dict[str, str], log_dir: Path) -> Child:
        child = Child(name, argv, env=env, log_dir=log_dir)
        self.children.append(child)
        return child

    def __enter__(self) -> Group:
        return self

    def __exit__(self, *_exc: object) -> None:
        for child in reversed(self.children):
            if child.proc.poll() is None:
                child.signal(signal.SIGTERM)
        deadline = time.monotonic() + 3.0
        for child in self.children:
            child.wait(max(0.0, deadline - time.monotonic()))
            child.close()
