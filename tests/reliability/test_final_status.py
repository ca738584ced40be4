"""A node's last word reaches a subscriber that listens, even when its process exits right after.

100 nodes end against one listening subscriber, in processes that exit right after finishing
them, as every fxts process does; each had sent a burst the listener is still working through.
Every final status must arrive (docs/reliability.md, "The last word"). Before the fix 49 to 93
of the 100 arrived.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
NODES = HERE / "final_status_nodes.py"
ROUNDS, PER_ROUND, BURST, AT_ONCE = 10, 10, 150, 5
"""10 processes of 10 nodes, 5 at a time: 100 node exits; each node sends 150 messages before
its end (about 20 s in all on two loaded cores)."""
PROCESS_TIMEOUT_S = 180.0
"""Bounds only a process that hangs (a round takes a few seconds)."""
ARRIVAL_TIMEOUT_S = 30.0
"""After the last process has exited: an acknowledged final status is in the listener's history
and printed within its next spins; one that never comes was lost."""


def _lines(stream, out: queue.Queue[str]) -> None:
    for line in stream:
        out.put(line.rstrip("\n"))


def test_every_final_status_reaches_a_listening_subscriber(processes) -> None:
    listener = processes.start(sys.executable, NODES, "listener")
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_lines, args=(listener.stdout, lines), daemon=True).start()
    deadline = time.monotonic() + PROCESS_TIMEOUT_S
    while lines.get(timeout=max(0.0, deadline - time.monotonic())) != "listening":
        pass

    expected = {f"/final_{r}_{i}" for r in range(ROUNDS) for i in range(PER_ROUND)}
    for first in range(0, ROUNDS, AT_ONCE):
        procs = [processes.start(sys.executable, NODES, "nodes", str(r), str(PER_ROUND), str(BURST))
                 for r in range(first, min(ROUNDS, first + AT_ONCE))]
        for proc in procs:
            out, _ = proc.communicate(timeout=PROCESS_TIMEOUT_S)
            assert proc.returncode == 0, out

    received: set[str] = set()
    deadline = time.monotonic() + ARRIVAL_TIMEOUT_S
    while not expected <= received:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            break
        if line.startswith("final "):
            received.add(line.removeprefix("final "))
    missing = sorted(expected - received)
    assert not missing, f"received {len(expected) - len(missing)} of {len(expected)} final statuses; lost: {missing}"
