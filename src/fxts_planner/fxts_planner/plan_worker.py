"""The MPC solved in a process of its own, so that a realtime 10 kHz loop never waits for it.

The paper's point is a slow planner beside a fast controller. In one Python process a solve on
another *thread* does not give that: the interpreter runs one thread at a time, and Clarabel's
solve holds it for its whole length (measured here: a 50 us loop beside 1.5 ms solves went 10 to
28 ms without a turn). So in realtime the planner node hands each boundary state to a
:class:`PlanWorker`, a child process (``spawn``: nothing of the parent's DDS threads is copied)
that holds its own :class:`fxts_planner.mpc.MpcPlanner`, and picks the plan up when it is done,
while the loop goes on. In lockstep the graph waits for the plan anyway, and it is solved in place.

ROS-free: the child imports only the planner's mathematics.
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from fxts_planner.mpc import MpcPlanner, MpcSettings, Plan

__all__ = ["PlanWorker", "WorkerError"]

START_TIMEOUT_S = 60.0
"""The child's start (imports and the first build): seconds on a loaded machine."""


class WorkerError(RuntimeError):
    """The planner's process failed or went away; the message says why."""


def _serve(conn: Connection, settings: MpcSettings, a: Any, b: Any) -> None:
    """The child: build once, then answer every state with its plan until told to stop."""
    try:
        planner = MpcPlanner(settings, a, b)
        planner.reset()
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which refuses to configure
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            request = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if request is None:
            return
        tag, x = request
        if tag == "reset":
            planner.reset()
            continue
        try:
            conn.send(("plan", planner.solve(np.asarray(x, dtype=float))))
        except Exception as exc:  # noqa: BLE001 - the parent reports it as the node's failure
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class PlanWorker:
    """A child process solving the MPC; :meth:`submit` a state, :meth:`take` the plan when done."""

    def __init__(self, settings: MpcSettings, a: Any, b: Any) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, settings, np.asarray(a), np.asarray(b)),
                                 name="fxts-plan-worker", daemon=True)
        self._proc.start()
        child.close()
        self.busy = False
        """A state was submitted and its plan not taken yet."""
        if not self._conn.poll(START_TIMEOUT_S):
            self.close()
            msg = f"the planner's process did not start within {START_TIMEOUT_S:g} s"
            raise WorkerError(msg)
        tag, detail = self._receive()
        if tag != "ready":
            self.close()
            msg = f"the planner's process could not build the MPC: {detail}"
            raise WorkerError(msg)

    def _receive(self) -> tuple[str, Any]:
        try:
            return self._conn.recv()  # type: ignore[no-any-return]
        except (EOFError, OSError) as exc:
            msg = f"the planner's process went away ({type(exc).__name__})"
            raise WorkerError(msg) from exc

    def submit(self, x: Any) -> None:
        """Solve for the state ``x`` (at most one at a time)."""
        if self.busy:
            msg = "a plan is already being solved"
            raise WorkerError(msg)
        self._conn.send(("solve", [float(v) for v in x]))
        self.busy = True

    def take(self) -> Plan | None:
        """The plan of the submitted state once it is done (never waits), else None."""
        if not self.busy or not self._conn.poll():
            return None
        self.busy = False
        tag, detail = self._receive()
        if tag != "plan":
            msg = f"the planner's process failed: {detail}"
            raise WorkerError(msg)
        return detail  # type: ignore[no-any-return]

    def reset(self) -> None:
        """Forget the previous plan (a new run)."""
        if self.busy:
            self._receive()
            self.busy = False
        self._conn.send(("reset", None))

    def close(self) -> None:
        """Stop the child (it exits when told, or with its parent)."""
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._proc.join(2.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(2.0)
        self._conn.close()
