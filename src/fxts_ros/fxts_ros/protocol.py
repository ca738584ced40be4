"""The graph's protocol, in one place: which step, which plan, and how long to wait for them.

docs/protocol.md says it in words; the nodes apply it through these small, ROS-free rules, in every
composition alike, so the trajectory does not depend on where the nodes run:

* :class:`CommandWait` (the plant, lockstep): after publishing state k it waits for the one valid
  command answering k; commands for any other step are rejected; past its deadline the run fails.
* :class:`StateSequence` (the controller and the planner): which states move the stream forward
  (lockstep: exactly the next step; realtime: a later step, following the stream again after a
  run of states that do not).
* :class:`PlanWait` (the controller, lockstep): a boundary state waits for the plan made from it,
  until its deadline; then it is answered with what the controller holds.
* :func:`boundary` (everyone): the period index of a time and whether it lies on a boundary.

Where the nodes share a process the step loop (:mod:`fxts_ros.step_loop`) hands each one its input
directly and calls them in the graph's order, so the waits are met at once; across processes the
same rules wait for messages.
"""

from __future__ import annotations

import math
from typing import Generic, TypeVar

__all__ = ["RESYNC_AFTER", "CommandWait", "PlanWait", "StateSequence", "boundary"]

S = TypeVar("S")

RESYNC_AFTER = 100
"""Realtime: consecutive states that do not move forward before the stream is followed again."""


def boundary(t_ns: int, period_ns: int) -> tuple[int, bool]:
    """``(i, on_boundary)``: the period index ``floor(t/T)`` and whether ``t == i T`` (integer ns)."""
    i, rem = divmod(t_ns, period_ns)
    return i, rem == 0


class CommandWait:
    """The plant's wait for the command of the step it published last (lockstep)."""

    __slots__ = ("awaiting", "command", "deadline", "wait_s")

    def __init__(self) -> None:
        self.awaiting = 0
        """The step whose command is awaited."""
        self.command: float | None = None
        """The valid command for :attr:`awaiting` once it came."""
        self.deadline = math.inf
        self.wait_s = 0.0

    def expect(self, step: int, now: float, wait_s: float) -> None:
        """State ``step`` went out at ``now``: its command must come within ``wait_s``."""
        self.awaiting = step
        self.command = None
        self.wait_s = wait_s
        self.deadline = now + wait_s

    def offer(self, step: int, u: float) -> bool:
        """A finite command for ``step``: taken if it is the first for the awaited step."""
        if step != self.awaiting or self.command is not None:
            return False
        self.command = u
        return True

    def resume(self, now: float) -> None:
        """The plant was inactive: the wait starts again (the time was not the controller's)."""
        self.deadline = now + self.wait_s

    def overdue(self, now: float) -> bool:
        return self.command is None and now > self.deadline


class StateSequence:
    """Which states of a stream a reader takes, in lockstep or in realtime."""

    __slots__ = ("last_step", "last_t_ns", "lockstep", "restarted", "run")

    def __init__(self, *, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.last_step = -1
        """The newest state taken (-1: none yet)."""
        self.last_t_ns = -1
        self.run = 0
        self.restarted = False
        """The last state accepted restarted the stream (realtime; see :meth:`accept`)."""

    def accept(self, step: int, t_ns: int, *, waiting: bool = False) -> bool:
        """Whether the state moves the stream forward (it is then the newest taken).

        Lockstep: exactly the next step with a later stamp, and none while a boundary state waits
        for its plan (``waiting``): a duplicate, an old step, a jump ahead or a stamp going
        backwards comes from another publisher. Realtime: a later step and stamp; after
        :data:`RESYNC_AFTER` states in a row that are not, the stream is followed again
        (:attr:`restarted`): the held position was the outlier (a forged state far ahead, or the
        plant restarted).
        """
        self.restarted = False
        if self.last_step < 0:
            ok = True
        elif self.lockstep:
            ok = not waiting and step == self.last_step + 1 and t_ns > self.last_t_ns
        elif step > self.last_step and t_ns > self.last_t_ns:
            self.run = 0
            ok = True
        else:
            self.run += 1
            ok = self.restarted = self.run > RESYNC_AFTER
            if ok:
                self.run = 0
        if ok:
            self.last_step, self.last_t_ns = step, t_ns
        return ok


class PlanWait(Generic[S]):
    """A boundary state waiting for the plan made from it (the controller, lockstep)."""

    __slots__ = ("deadline", "period", "state")

    def __init__(self) -> None:
        self.state: S | None = None
        self.period = -1
        self.deadline = 0.0

    def hold(self, state: S, period: int, deadline: float) -> None:
        self.state, self.period, self.deadline = state, period, deadline

    def release(self) -> S | None:
        state, self.state = self.state, None
        return state

    def met_by(self, plan_period: int) -> bool:
        """A plan of ``plan_period`` answers the held state."""
        return self.state is not None and plan_period >= self.period

    def overdue(self, now: float) -> bool:
        return self.state is not None and now > self.deadline
