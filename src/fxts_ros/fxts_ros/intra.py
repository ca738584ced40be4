"""Intra-process delivery between nodes composed in one process, in the spirit of rclcpp's.

rclpy has no intra-process manager: two nodes in one process exchange messages through DDS,
which serialises, copies and wakes a listener thread for every message. Here a composed node
publishes through an :class:`Outlet` instead:

* the 10 kHz types (the state, the command, the controller's status, /clock: those with a layout
  in :mod:`fxts_ros.cdr`) travel as plain values (:mod:`fxts_ros.samples`). A subscriber in the
  process that takes samples gets the sample **handed over directly**, inside ``publish``: its
  callback only stores it (checks included) and the node acts on it when the step loop
  (:mod:`fxts_ros.step_loop`) or the host's loop calls it next, so the order of the work is the
  loop's, never the publisher's. A subscriber that wants message objects gets one built from the
  sample, queued on the :class:`Bus` and delivered when the host dispatches;
* any other type is queued as the message object itself (ownership passes with it: a publisher
  never modifies a message after publishing it);
* the recorder in the same process (a *tap*) gets every message serialised once, with its
  publish time, at once;
* DDS gets those same bytes when a subscriber outside the process is matched, so outside tools
  (echo, a second recorder, ``ros2 topic echo``) see every message while they are there, and
  the loop pays nothing for them while they are not (rclcpp's intra-process publish decides the
  same way). A late joiner therefore finds no TRANSIENT_LOCAL history of what was published
  before it came (the in-process recorder has all of it), except on outlets that keep their
  history (``keep_history``: the low-rate ones, diagnostics and plans, whose cost is nil) and on
  outlets with no reader in the process at all, which publish like any rclpy publisher.

A topic with an in-process publisher is delivered to in-process subscribers by the bus only. A
publisher outside the process (a foreign node, a replay) must still reach them, so the host
subscribes them through DDS as well once it sees such a publisher. Those DDS subscriptions then
also receive this process's own publications whenever an outside subscriber makes the outlet
publish to DDS (rclpy cannot set ``ignore_local_publications``): the bus remembers the bytes it
sent to DDS on such topics and :meth:`Bus.is_echo` tells those copies from foreign messages.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.duration import Duration
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile

from fxts_ros.cdr import layout_of, serializer
from fxts_ros.qos import STREAM_DEPTH

__all__ = ["Bus", "ComponentError", "Outlet", "Route", "Tap"]

ECHO_MEMORY = STREAM_DEPTH
"""Messages remembered per topic to recognise this process's own coming back through DDS: as deep
as the writers' history (about 2 MB per topic, filled only while an outside subscriber listens)."""


class ComponentError(RuntimeError):
    """A hosted node raised while handling a message or doing its work; names the node."""

    def __init__(self, node: str, exc: BaseException) -> None:
        super().__init__(f"{node} raised {type(exc).__name__}: {exc}")
        self.node = node
        self.exc = exc


@dataclass(frozen=True)
class Route:
    """An in-process subscriber: the callback of node ``owner`` for messages on ``topic``."""

    topic: str
    callback: Callable[[Any], None]
    owner: str


@dataclass(frozen=True)
class Tap:
    """An in-process recorder: ``callback((outlet, data, publish_time_ns))`` for every publication,
    called inside ``publish`` (it only writes, and publishes nothing).

    ``writer``, when given, is asked once per outlet for a ``write(data, publish_time_ns)`` of its
    own, which the outlet then calls instead of ``callback``: a recorder can hand back its file's
    own writing call for the topic, with nothing of Python between the loop and the writer."""

    callback: Callable[[tuple[Outlet, bytes, int]], None]
    owner: str
    writer: Callable[[Outlet], Callable[[bytes, int], None]] | None = None


FORWARD_DEPTH = 4096
"""Messages waiting for outside tools beyond which the oldest are dropped (about 0.1 s at 10 kHz)."""
FORWARD_BATCH = 64
"""Messages the forwarder publishes before it lets the loop run again."""


class Forwarder:
    """Publishes to DDS, from a thread of its own, what the loop hands over for outside tools.

    When the recorder is in the process, an outside subscriber is a tool (an echo, a viewer, a
    second recorder) and the bag does not depend on it. As ros2_control's
    ``realtime_tools::RealtimePublisher`` does, the loop then only queues the serialised message
    and never waits for DDS: a tool that does not keep up makes the queue overflow and loses its
    own copies (the oldest first, counted in :attr:`dropped`), never slows the loop by more than
    the forwarder's share of the interpreter, which it gives back after every ``FORWARD_BATCH``.
    """

    def __init__(self, depth: int = FORWARD_DEPTH) -> None:
        self._queue: deque[tuple[Publisher, bytes]] = deque()
        self._depth = depth
        self.dropped = 0
        """Messages outside tools lost because they lagged (the oldest were dropped)."""
        self.forwarded = 0
        self.errors = 0
        self._put = 0
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()
        self._stopping = False
        self._flushed = threading.Condition()
        self._flushing = 0

    def put(self, publisher: Publisher, data: bytes) -> None:
        q = self._queue
        if len(q) >= self._depth:
            try:
                q.popleft()
            except IndexError:  # the forwarder took it meanwhile
                pass
            else:
                self.dropped += 1
        q.append((publisher, data))
        self._put += 1
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="fxts-forwarder", daemon=True)
            self._thread.start()
        if not self._wake.is_set():
            self._wake.set()

    def _run(self) -> None:
        q = self._queue
        while True:
            self._wake.wait()
            self._wake.clear()
            while q:
                for _ in range(FORWARD_BATCH):
                    try:
                        publisher, data = q.popleft()
                    except IndexError:
                        break
                    try:
                        publisher.publish(data)
                    except Exception:  # noqa: BLE001 - a tool's loss; the loop must not notice
                        self.errors += 1
                    else:
                        self.forwarded += 1
                if self._flushing:
                    with self._flushed:
                        self._flushed.notify_all()
                time.sleep(0.0005)  # gives the interpreter back to the loop
            if self._stopping:
                return

    def flush(self, timeout_s: float) -> bool:
        """Wait until everything put so far has been handed to DDS (or dropped); False if that
        took longer than ``timeout_s``. Only then can a wait for acknowledgements cover it."""
        target = self._put

        def handed() -> bool:
            return self.forwarded + self.errors + self.dropped >= target

        with self._flushed:
            self._flushing += 1
            try:
                return self._flushed.wait_for(handed, timeout_s)
            finally:
                self._flushing -= 1

    def close(self, timeout_s: float = 2.0) -> None:
        """Forward what is queued (within ``timeout_s``; what is left then counts as dropped),
        then stop the thread: the publishers are destroyed next."""
        self._stopping = True
        if self._thread is None:
            return
        self._wake.set()
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            self.dropped += len(self._queue)
            self._queue.clear()
            self._thread.join(1.0)


class Bus:
    """The queue of in-process deliveries and the routing table of one process."""

    def __init__(self) -> None:
        self._queue: deque[tuple[Callable[[Any], None], Any, str]] = deque()
        self._routes: dict[str, list[Route]] = {}
        self._direct: dict[str, list[Route]] = {}
        self._outlets: dict[str, list[Outlet]] = {}
        self.taps: list[Tap] = []
        self.local_dds: dict[str, int] = {}
        """DDS subscriptions of hosted nodes per topic (matched to our own publishers too)."""
        self._echo: dict[str, tuple[deque[bytes], set[bytes]]] = {}
        self.forwarder = Forwarder()

    # -- wiring ------------------------------------------------------------------------------
    def add_outlet(self, outlet: Outlet) -> None:
        self._outlets.setdefault(outlet.topic, []).append(outlet)

    def add_route(self, route: Route, *, direct: bool = False) -> None:
        """Subscribe ``route`` in-process: handed over inside ``publish`` (``direct``: samples,
        to a callback that only stores them) or queued (message objects)."""
        (self._direct if direct else self._routes).setdefault(route.topic, []).append(route)

    def routes(self, topic: str) -> list[Route]:
        """The queued in-process subscribers of ``topic`` (the list the outlets deliver to: it grows)."""
        return self._routes.setdefault(topic, [])

    def direct_routes(self, topic: str) -> list[Route]:
        """The in-process subscribers of ``topic`` that take samples handed over directly."""
        return self._direct.setdefault(topic, [])

    def outlets(self, topic: str) -> list[Outlet]:
        return self._outlets.get(topic, [])

    def refresh(self) -> None:
        """Every outlet looks again whether outside tools listen (see :meth:`Outlet.refresh`)."""
        for outlets in self._outlets.values():
            for outlet in outlets:
                outlet.refresh()

    # -- delivery ----------------------------------------------------------------------------
    def enqueue(self, callback: Callable[[Any], None], item: Any, owner: str) -> None:
        self._queue.append((callback, item, owner))

    @property
    def pending(self) -> bool:
        return bool(self._queue)

    def dispatch(self) -> int:
        """Deliver everything queued, including what the callbacks publish; return how many.

        Raises :class:`ComponentError` naming the node whose callback raised.
        """
        q = self._queue
        pop = q.popleft
        n = 0
        while q:
            callback, item, owner = pop()
            try:
                callback(item)
            except Exception as exc:
                raise ComponentError(owner, exc) from exc
            n += 1
        return n

    def drain(self, report: Callable[[ComponentError], None]) -> None:
        """Deliver everything queued, handing each failure to ``report`` and going on (at the
        end of a run: what the recorder is still owed must reach it whatever else fails)."""
        while self._queue:
            try:
                self.dispatch()
            except ComponentError as exc:
                report(exc)

    def sent_to_dds(self, topic: str, data: bytes) -> None:
        """Remember ``data`` as this process's own (a DDS subscription created later still gets
        it from the writer's TRANSIENT_LOCAL history, so the memory is kept from the start)."""
        memory = self._echo.get(topic)
        if memory is None:
            memory = self._echo[topic] = (deque(maxlen=ECHO_MEMORY), set())
        order, seen = memory
        if len(order) == order.maxlen:
            seen.discard(order[0])
        order.append(data)
        seen.add(data)

    def is_echo(self, topic: str, data: bytes) -> bool:
        """Whether ``data`` taken from DDS on ``topic`` is one of this process's own messages."""
        memory = self._echo.get(topic)
        return memory is not None and data in memory[1]


class Outlet:
    """A composed node's publisher: in-process subscribers, the in-process recorder, and DDS."""

    def __init__(self, bus: Bus, publisher: Publisher, *, owner: str, keep_history: bool = False,
                 outside_are_tools: bool = False) -> None:
        self._bus = bus
        self.publisher = publisher
        self.owner = owner
        self.topic: str = publisher.topic_name
        self.msg_type = publisher.msg_type
        self.qos: QoSProfile = publisher.qos_profile
        self.type_name = _type_name(publisher.msg_type)
        self.count = 0
        """Messages published (the sequence number of the last one)."""
        self._routes = bus.routes(self.topic)
        self._direct = bus.direct_routes(self.topic)
        self._taps = bus.taps
        self._writes: list[tuple[Callable[..., None], Tap, bool]] | None = None
        """Per tap: its writer for this outlet, or its callback (built at the first message)."""
        self._handle = publisher.handle
        self.layout = layout_of(publisher.msg_type)
        """How the type travels as a sample (:mod:`fxts_ros.cdr`), or None: as messages only."""
        self._serialize = serializer(publisher.msg_type)
        self._pack = self.layout.pack if self.layout is not None else self._serialize
        self._keep_history = keep_history
        self._to_tools = outside_are_tools
        self._tools = False
        """Whether outside tools listen (``outside_are_tools``): looked up by :meth:`refresh`, not on
        every message (the lookup costs more than packing one)."""
        bus.add_outlet(self)

    def outside_subscribers(self) -> int:
        """Matched DDS subscriptions that are not this process's own."""
        return self._handle.get_subscription_count() - self._bus.local_dds.get(self.topic, 0)

    def refresh(self) -> None:
        """Look again whether outside tools listen (the host does it with its services: a tool that
        comes loses at most its first tenth of a second, which it may)."""
        self._tools = self.outside_subscribers() > 0

    def local_reader_names(self) -> list[str]:
        """Full names of the in-process readers (subscribers and the recorder)."""
        return [r.owner for r in (*self._direct, *self._routes)] + [t.owner for t in self._taps]

    def subscriber_count(self) -> int:
        """In-process subscribers (the recorder counted once) and outside ones."""
        local = len(self._direct) + len(self._routes) + (1 if self._taps else 0)
        return local + max(0, self.outside_subscribers())

    def publish(self, msg: Any) -> None:
        """Hand ``msg`` to every subscriber; the caller must not modify it afterwards."""
        layout = self.layout
        if layout is not None:
            self._publish_sample(layout.from_msg(msg), msg)
            return
        bus = self._bus
        self.count += 1
        for route in self._routes:
            bus.enqueue(route.callback, msg, route.owner)
        self._out(self._serialize, msg)

    def publish_sample(self, sample: Any) -> None:
        """Hand ``sample`` (of :attr:`layout`'s type) to every subscriber, as a message where one
        wants a message."""
        self._publish_sample(sample, None)

    def _publish_sample(self, sample: Any, msg: Any) -> None:
        self.count += 1
        # The recorder's copy first: what a reader then does (raising included) cannot lose it.
        self._out(self._pack, sample)
        for route in self._direct:
            try:
                route.callback(sample)
            except Exception as exc:
                raise ComponentError(route.owner, exc) from exc
        if self._routes:
            if msg is None:
                msg = self.layout.to_msg(sample)  # type: ignore[union-attr]
            bus = self._bus
            for route in self._routes:
                bus.enqueue(route.callback, msg, route.owner)

    def _out(self, serialize: Callable[[Any], bytes], value: Any) -> None:
        """The recorder's copy, and DDS's when someone outside listens (or nobody inside does)."""
        taps = self._taps
        local = bool(taps or self._routes or self._direct)
        outside = self._keep_history or not local or (self._tools if self._to_tools else self.outside_subscribers() > 0)
        if not (taps or outside):
            return
        data = serialize(value)
        if taps:
            writes = self._writes
            if writes is None or len(writes) != len(taps):
                writes = self._writes = [(t.writer(self), t, True) if t.writer is not None else (t.callback, t, False)
                                         for t in taps]
            t_ns = time.time_ns()
            for write, tap, direct in writes:
                try:
                    if direct:
                        write(data, t_ns)
                    else:
                        write((self, data, t_ns))
                except Exception as exc:
                    raise ComponentError(tap.owner, exc) from exc
        if outside:
            if local:  # a DDS subscription of this process may see it come back
                self._bus.sent_to_dds(self.topic, data)
            if self._to_tools:
                self._bus.forwarder.put(self.publisher, data)
            else:  # graph nodes (the recorder) in other processes: everything, as from rclpy
                self.publisher.publish(data)

    def wait_for_all_acked(self, timeout_s: float, *, tools: bool = False) -> bool:
        """Wait until outside reliable subscribers acknowledged everything (in-process ones have it).

        When this process hosts the whole graph the bag has every message already, and an
        outside subscriber is a tool that may lose its own copies of the streams: a slow one must
        not hold up the end of the run, so there is nothing to wait for, unless ``tools`` (a
        node's final status, which every matched subscriber must get). What the forwarder still
        holds is then published first: a sample the writer has not sent yet is not waited for.
        """
        if self._to_tools:
            if not tools:
                return True
            deadline = time.monotonic() + timeout_s
            if not self._bus.forwarder.flush(timeout_s):
                return False
            timeout_s = max(0.0, deadline - time.monotonic())
        return self.publisher.wait_for_all_acked(timeout=Duration(seconds=timeout_s))


def _type_name(msg_type: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message class."""
    module = msg_type.__module__.split(".")
    return f"{module[0]}/{module[1]}/{msg_type.__name__}"
