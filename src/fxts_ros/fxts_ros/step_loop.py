"""The step loop: in the process that hosts the plant, one owner of the order of every step.

As ros2_control's controller manager runs ``read(); update(); write();`` over its hardware and
controllers, this loop calls, each step and in the graph's order (:mod:`fxts_ros.graph`):

1. the plant (its write, then its read: it applies the command it holds for step k-1, steps, and
   publishes state k and /clock; in realtime, when step k is due by the wall clock);
2. every hosted ``boundary`` and ``update`` role (the planner, which acts on a boundary state, and
   the controller, which answers state k).

What each publishes on the 10 kHz streams is handed to the readers in the process directly, as
plain values (:mod:`fxts_ros.intra`): the state to the planner and the controller, the command to
the plant; the plan goes as a message (once a period). The recorder gets every message serialised
once, and outside tools the same bytes. When everything the plant needs comes from this process
the next step follows at once; otherwise (a node in another process, a node of your own that
answers by messages, a paused node) the loop serves everything (:class:`fxts_ros.event_loop.EventLoop`)
until the plant has what it waits for or its deadline (:mod:`fxts_ros.protocol`).

Other nodes of the process (the recorder) are polled every ``DDS_PERIOD_S``, and the timers and
services are served every ``SERVICE_PERIOD_S``, as by the event loop.

It times the work of every step it makes (the plant's step to the last update, waits excluded)
and says at the end how long it took (:class:`WorkTimes`): the loop's headroom, in the log.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from fxts_ros.event_loop import DDS_PERIOD_S, SERVICE_PERIOD_S, EventLoop
from fxts_ros.intra import ComponentError

if TYPE_CHECKING:
    from fxts_ros.component import Component
    from fxts_ros.container import Container
    from fxts_ros.stop import StopSignals

__all__ = ["Plant", "StepLoop"]

SPIN_BELOW_S = 0.0002
"""Realtime: a step due sooner than this is waited for by polling (a wait set costs more)."""


class Plant(Protocol):
    """What the step loop needs of the plant besides being a component."""

    def next_poll(self) -> float:
        """When the plant can step next (``time.monotonic()``; 0: now, ``inf``: it waits for an input)."""
        ...


class WorkTimes:
    """A histogram of each step's work (1 us bins up to 10 ms): percentiles without keeping every value."""

    BINS = 10_000

    def __init__(self) -> None:
        self.counts = [0] * (self.BINS + 1)
        self.n = 0
        self.max_ns = 0

    def add(self, ns: int) -> None:
        self.counts[min(ns // 1000, self.BINS)] += 1
        self.n += 1
        if ns > self.max_ns:
            self.max_ns = ns

    def percentile_us(self, q: float) -> float:
        """The smallest bin (its upper edge, us) below which a share ``q`` of the steps fall."""
        want, seen = q * self.n, 0
        for us, c in enumerate(self.counts):
            seen += c
            if seen >= want:
                return float(us + 1)
        return float(self.BINS)

    def line(self) -> str:
        if not self.n:
            return "no steps"
        p = self.percentile_us
        return (f"{self.n} steps; work per step (state out to the last update, waits excluded) p50 {p(0.5):.0f} us, "
                f"p99 {p(0.99):.0f} us, p99.9 {p(0.999):.0f} us, max {self.max_ns / 1e3:.0f} us")


class StepLoop:
    """Drives a container that hosts the plant; see the module docstring."""

    def __init__(self, host: Container, plant: Component, updaters: Sequence[Component]) -> None:
        self.host = host
        self.plant = plant
        self.updaters = list(updaters)
        self.others = [c for c in host.components if c is not plant and c not in self.updaters]
        self.events = EventLoop(host)
        self.work = WorkTimes()

    def run(self, stop: StopSignals) -> None:
        """Until the plant (or a node that fails) ends the run, or ``stop``."""
        host, plant, updaters, others, events = self.host, self.plant, self.updaters, self.others, self.events
        bus = host.bus
        next_poll = plant.next_poll  # type: ignore[attr-defined]
        steps_of = plant.steps_made  # type: ignore[attr-defined]
        clock = time.perf_counter_ns
        add_work = self.work.add
        next_others = 0.0
        current = plant  # named when it raises
        try:
            while not stop.requested:
                now = time.monotonic()
                current = plant
                k0 = steps_of()
                t0 = clock()
                plant.poll(now)
                for node in updaters:
                    if bus.pending:
                        bus.dispatch()  # the plan reaches the controller before it answers
                    current = node
                    node.poll(now)
                if bus.pending:
                    bus.dispatch()
                if steps_of() != k0:
                    add_work(clock() - t0)
                if plant.done or host.ended():
                    break
                if now >= next_others:
                    next_others = now + DDS_PERIOD_S
                    for node in others:
                        if not node.done:
                            current = node
                            node.poll(now)
                    events.take_waiting()
                    if now >= events.next_service:
                        events.next_service = now + SERVICE_PERIOD_S
                        host.serve()
                due = next_poll()
                if due - time.monotonic() < SPIN_BELOW_S:
                    continue  # the next step now (lockstep: its command is here; realtime: it is due)
                # The plant waits for what does not come from this process (or for the wall
                # clock): serve everything meanwhile.
                events.iterate(until=due)
        except ComponentError as exc:
            host.fail(exc)
        except Exception as exc:  # noqa: BLE001 - a node's poll, or the loop's own machinery
            host.fail(ComponentError(current.full_name, exc))
        finally:
            events.close()
            print(f"fxts step loop: {self.work.line()}", file=sys.stderr, flush=True)
