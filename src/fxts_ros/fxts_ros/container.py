"""The container: one process hosting any subset of the fxts nodes, and the loop that drives them.

rclpy has no component container, so this is ours, from rclpy's public pieces plus the two
internal calls its own executors make (``_rclpy.WaitSet`` and ``take_message``). It owns the
process's loop, as ros2_control's controller manager and rclcpp's containers do:

1. deliver everything queued on the in-process bus (:mod:`fxts_ros.intra`), callbacks included;
2. poll every node (:meth:`fxts_ros.component.Component.poll`; the plant steps here), delivering
   what each one publishes before the next is polled;
3. take what DDS has for the nodes' outside subscriptions: at once when the loop is idle (it
   then blocks in one reused wait set until a message or the earliest time a node asked for),
   at most every ``DDS_PERIOD_S`` while in-process traffic keeps it busy;
4. every ``SERVICE_PERIOD_S`` serve the rclpy executor (timers, parameter services) and look for
   publishers outside the process on topics delivered in-process (a foreign publisher: its
   messages must reach the in-process subscribers too, so they get a DDS subscription then).

rclpy's stock executors rebuild a wait set and wrap every callback in a task on each spin, which
costs more than a 10 kHz step; the executor is therefore left the slow work only.

A node that raises ends the run: the container names it, finishes every node (the recorder
last, so the bag is complete up to the fault) and exits 1.
"""

from __future__ import annotations

import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context

from fxts_ros.component import Component
from fxts_ros.managed import ManagedComponent
from fxts_ros.intra import Bus, ComponentError, Outlet, Route

__all__ = ["Container", "StopFlag", "run"]

SERVICE_PERIOD_S = 0.1
"""Timers and parameter services are answered within this (docs/performance.md: serving the
executor more often cost more than the steps in between)."""
DDS_PERIOD_S = 0.001
"""While in-process traffic keeps the loop busy, outside messages are taken this often."""
OUTSIDE_DEPTH = 100
"""DDS history of a publisher whose messages the in-process recorder keeps: outside tools only
read it, and a deep history lets a reliable tool that lags make the writer repair thousands of
samples (measured: the loop ran at a quarter of its speed with one such reader attached)."""
SPIN_BELOW_S = 0.0002
"""Waits shorter than this are spent polling (a realtime step is due within it)."""
IDLE_WAIT_S = 0.05
"""Longest single wait when no node asked to be polled sooner (stop requests are seen then)."""


class StopFlag:
    """Set by SIGINT/SIGTERM; the loop looks at it between steps."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""

    def __call__(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.signal_name = signal.Signals(signum).name


@dataclass
class _Request:
    node: Component
    msg_type: Any
    topic: str
    callback: Callable[[Any], None]
    qos: QoSProfile
    wanted_cdr: Callable[[bytes], bool] | None = None


class Container:
    """Hosts nodes in one rclpy context and drives them; see the module docstring."""

    def __init__(self, *, context: Any = None, outside_are_tools: bool = False) -> None:
        self.context = context if context is not None else get_default_context()
        self.bus = Bus()
        self.outside_are_tools = outside_are_tools
        """True when this process hosts the whole graph, the recorder included: every subscriber
        outside it is then a tool, which may lose its own copies (see :mod:`fxts_ros.intra`);
        otherwise other processes hold graph nodes, which must get everything."""
        self.components: list[Component] = []
        self.executor = SingleThreadedExecutor(context=self.context)
        self.failure: str | None = None
        self._requests: list[_Request] = []
        self._foreign_watch: list[_Request] = []
        self._dds: list[tuple[Any, Callable[[Any], None], str]] = []  # (subscription, handler, owner)
        self._waitset: Any = None
        self._waitset_key: tuple[int, ...] = ()
        self._executor_nodes = 0
        self._finished = False

    # -- hosting -----------------------------------------------------------------------------
    def add(self, factory: Callable[..., Component]) -> Component:
        """Create a node with this container as its host (raises ValueError on bad parameters)."""
        node = factory(host=self)
        self.components.append(node)
        if node.serves_executor:
            self.executor.add_node(node)
            self._executor_nodes += 1
        return node

    def outlet(self, node: Component, msg_type: Any, topic: str, qos: QoSProfile, *,
               keep_history: bool = False) -> Outlet:
        if self.outside_are_tools and qos.history == HistoryPolicy.KEEP_LAST and qos.depth > OUTSIDE_DEPTH:
            qos = QoSProfile(history=qos.history, depth=OUTSIDE_DEPTH, reliability=qos.reliability,
                             durability=qos.durability)
        return Outlet(self.bus, node.create_publisher(msg_type, topic, qos), owner=node.full_name,
                      keep_history=keep_history, outside_are_tools=self.outside_are_tools)

    def subscribe(self, node: Component, msg_type: Any, topic: str, callback: Callable[[Any], None],
                  qos: QoSProfile, *, wanted_cdr: Callable[[bytes], bool] | None = None) -> None:
        self._requests.append(_Request(node, msg_type, node.resolve_topic_name(topic), callback, qos, wanted_cdr))

    def wire(self) -> None:
        """Route every subscription: in-process where a hosted node publishes it, else DDS."""
        for req in self._requests:
            if self.bus.outlets(req.topic):
                self.bus.add_route(Route(req.topic, req.callback, req.node.full_name))
                self._foreign_watch.append(req)
            elif req.wanted_cdr is not None:
                handler = self._raw_handler(req, drop_echoes=False)
                sub = req.node.create_subscription(req.msg_type, req.topic, handler, req.qos, raw=True)
                self._dds.append((sub, handler, req.node.full_name))
            else:
                sub = req.node.create_subscription(req.msg_type, req.topic, req.callback, req.qos)
                self._dds.append((sub, req.callback, req.node.full_name))
        self._requests.clear()
        self._watch_foreign()
        for node in self.components:
            node.on_wired()

    def bring_up(self, *, autostart_only: bool = False) -> str | None:
        """Configure, then activate, the managed nodes (``autostart_only``: those whose
        ``autostart`` parameter is set), as a lifecycle manager would: configured in creation
        order, activated in reverse, so the plant (created first of them) starts last. Returns
        why one refused, or None."""
        managed = [c for c in self.components if isinstance(c, ManagedComponent) and (c.autostart or not autostart_only)]
        for node in managed:
            node.log_refusals = False  # the caller reports the refusal, in one line
        try:
            for node in managed:
                if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                    return node.refusal or f"{node.full_name}: configure refused"
            for node in reversed(managed):
                if node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                    return node.refusal or f"{node.full_name}: activate refused"
        finally:
            for node in managed:
                node.log_refusals = True
        return None

    def foreign_publishers(self, node: Component, topic: str) -> int:
        """Publishers of ``topic`` outside this process (DDS counts ours too)."""
        return node.count_publishers(topic) - len(self.bus.outlets(topic))

    def local_dds_subscription(self, topic: str, n: int = 1) -> None:
        """A hosted node subscribed ``topic`` through DDS although it is published in-process
        (``n = -1``: it destroyed such a subscription)."""
        self.bus.local_dds[topic] = self.bus.local_dds.get(topic, 0) + n

    def _watch_foreign(self) -> None:
        """Give in-process subscribers a DDS subscription once a publisher outside appears."""
        if not self._foreign_watch:
            return
        keep: list[_Request] = []
        for req in self._foreign_watch:
            infos = req.node.get_publishers_info_by_topic(req.topic)
            if len(infos) <= len(self.bus.outlets(req.topic)):
                keep.append(req)
                continue
            # As if it had existed from the start: a foreign publisher's history is asked for
            # whenever every publisher keeps one (a TRANSIENT_LOCAL reader matches no other).
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            profile = QoSProfile(
                history=req.qos.history, depth=req.qos.depth, reliability=req.qos.reliability,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
            )
            handler = self._raw_handler(req, drop_echoes=True)
            sub = req.node.create_subscription(req.msg_type, req.topic, handler, profile, raw=True)
            self.local_dds_subscription(req.topic)
            self._dds.append((sub, handler, req.node.full_name))
            req.node.get_logger().info(f"a publisher outside this process appeared on {req.topic}: subscribed through DDS too")
        self._foreign_watch = keep

    def _raw_handler(self, req: _Request, *, drop_echoes: bool) -> Callable[[bytes], None]:
        """A raw subscription's handler: deserialise what ``req.wanted_cdr`` accepts (all when
        None) for ``req.callback``; with ``drop_echoes``, not this process's own messages."""
        is_echo, topic, msg_type, callback = self.bus.is_echo, req.topic, req.msg_type, req.callback
        wanted = req.wanted_cdr or (lambda _data: True)

        def handler(data: bytes) -> None:
            # An echo was delivered in-process already.
            if not (drop_echoes and is_echo(topic, data)) and wanted(data):
                callback(deserialize_message(data, msg_type))

        return handler

    # -- the loop ----------------------------------------------------------------------------
    def _take(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for DDS messages; deliver what the container takes.

        Waits shorter than ``SPIN_BELOW_S`` are not worth a wait set (even a zero-timeout wait
        costs more than a 10 kHz step): the loop takes what is there and comes round again.
        """
        if timeout_s < SPIN_BELOW_S:
            self._take_waiting()
            return
        waiting = [(c, c.wait_handles()) for c in self.components if not c.done]
        extra = [h for _c, handles in waiting for h in handles]
        subs = [s for s, _h, _o in self._dds]
        key = (*map(id, subs), *map(id, extra))
        if not key:
            if timeout_s > 0:
                time.sleep(min(timeout_s, IDLE_WAIT_S))
            return
        if key != self._waitset_key:
            self._waitset = _rclpy.WaitSet(len(key), 0, 0, 0, 0, 0, self.context.handle)
            self._waitset_key = key
        ws = self._waitset
        ws.clear_entities()
        for s in subs:
            ws.add_subscription(s.handle)
        for s in extra:
            ws.add_subscription(s.handle)
        ws.wait(int(timeout_s * 1e9))
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        for c, handles in waiting:
            if any(h.handle.pointer in ready for h in handles):
                c.woken = True
        for entry in self._dds:
            if entry[0].handle.pointer in ready:
                self._take_all(*entry)

    def _take_waiting(self) -> None:
        """Take what waits on the container's DDS subscriptions, without a wait set (cheaper
        than even a zero-timeout wait while in-process traffic keeps the loop busy)."""
        for entry in self._dds:
            self._take_all(*entry)

    @staticmethod
    def _take_all(sub: Any, handler: Callable[[Any], None], owner: str) -> None:
        """Hand every message waiting on ``sub`` to ``handler``; a failure names ``owner``."""
        take = sub.handle.take_message
        try:
            while (taken := take(sub.msg_type, sub.raw)) is not None:
                handler(taken[0])
        except Exception as exc:
            raise ComponentError(owner, exc) from exc

    def _ended(self) -> bool:
        comps = self.components
        return any(c.done and (c.ends_run or c.exit_code) for c in comps) or all(c.done for c in comps)

    def spin(self, stop: StopFlag) -> None:
        """Drive the nodes until one that ends the run is done, a node fails, or ``stop``."""
        bus, comps = self.bus, self.components
        next_service = next_dds = 0.0
        try:
            while not stop.requested:
                delivered = bus.dispatch()
                now = time.monotonic()
                wake = now + IDLE_WAIT_S
                for c in comps:
                    if c.done:
                        continue
                    try:
                        w = c.poll(now)
                    except Exception as exc:
                        raise ComponentError(c.full_name, exc) from exc
                    if w < wake:
                        wake = w
                    if bus.pending:
                        # What a node's work published reaches the others before they are polled:
                        # in realtime the controller answers state k before the plant's next step.
                        delivered += bus.dispatch()
                if self._ended():
                    break
                if now >= next_service:
                    next_service = now + SERVICE_PERIOD_S
                    self._service()
                if delivered:
                    # Something was delivered after a node was polled (the plant's command):
                    # poll again at once; outside messages are taken every DDS_PERIOD_S meanwhile.
                    if now >= next_dds:
                        next_dds = now + DDS_PERIOD_S
                        self._take_waiting()
                    continue
                self._take(max(0.0, wake - time.monotonic()))
        except ComponentError as exc:
            self._fail(exc)
        except Exception as exc:  # noqa: BLE001 - the container's own machinery: still finish
            self._fail(ComponentError("the container", exc))

    def _service(self) -> None:
        try:
            for _ in range(self._executor_nodes):
                self.executor.spin_once(timeout_sec=0.0)
        except Exception as exc:
            # A timer or parameter-service callback (the executor does not say whose).
            raise ComponentError("a timer or service callback", exc) from exc
        self._watch_foreign()

    def _fail(self, exc: ComponentError) -> None:
        self.failure = str(exc)
        tb = "".join(traceback.format_exception(exc.exc))
        print(f"fxts container: {self.failure}; stopping every node\n{tb}", file=sys.stderr, flush=True)

    # -- the end -----------------------------------------------------------------------------
    def finish(self) -> None:
        """Finish every node in reverse order of creation (the recorder, created first, last),
        delivering in-process what each one's finish publishes before the next goes."""
        if self._finished:
            return
        self._finished = True

        def report(exc: ComponentError) -> None:
            print(f"fxts container: while stopping: {exc}", file=sys.stderr, flush=True)

        for node in reversed(self.components):
            self.bus.drain(report)
            try:
                node.finish()
            except Exception as exc:  # noqa: BLE001 - the others (the recorder) must still finish
                print(f"fxts container: {node.full_name} raised while finishing: {type(exc).__name__}: {exc}\n"
                      + traceback.format_exc(), file=sys.stderr, flush=True)
                if self.failure is None:
                    self.failure = f"{node.full_name} raised while finishing: {type(exc).__name__}: {exc}"
        fwd = self.bus.forwarder
        fwd.close()
        if fwd.dropped or fwd.errors:
            print(f"fxts container: outside subscribers lagged and lost {fwd.dropped} of "
                  f"{fwd.dropped + fwd.forwarded + fwd.errors} messages ({fwd.errors} failed to publish); "
                  "the recording has them all", file=sys.stderr, flush=True)

    def exit_code(self) -> int:
        if self.failure is not None:
            return 1
        return next((c.exit_code for c in self.components if c.exit_code), 0)

    def destroy(self) -> None:
        self.bus.forwarder.close()
        self._waitset = None  # it holds the subscriptions' handles
        self._waitset_key = ()
        for node in self.components:
            node.destroy_node()
        self.executor.shutdown(timeout_sec=0)


def run(factories: Sequence[Callable[..., Component]], args: Sequence[str] | None = None, *,
        prog: str | None = None, outside_are_tools: bool = False) -> int:
    """The process's ``main()``: host the nodes, drive them until done or stopped, finish cleanly.

    rclpy's own signal handlers would shut the context down at once, after which nothing can be
    published; ours only ask the loop to stop, so every node can publish its final diagnostics
    and wait for its outside subscribers' acknowledgements. A configuration error (``ValueError``
    while creating a node, or an ``autostart`` node refusing to configure) prints one line naming
    the parameter and exits 2, before anything runs. Managed nodes without ``autostart`` wait,
    unconfigured, for a lifecycle manager (:mod:`fxts_ros.managed`).
    ``outside_are_tools``: the nodes are the whole graph (see :class:`Container`).
    """
    prog = prog or sys.argv[0].rsplit("/", 1)[-1]
    stop = StopFlag()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    container = Container(outside_are_tools=outside_are_tools)
    try:
        try:
            for factory in factories:
                container.add(factory)
            container.wire()
            refused = container.bring_up(autostart_only=True)
            if refused is not None:
                raise ValueError(refused)
        except ValueError as exc:
            print(f"{prog}: configuration error: {exc}", file=sys.stderr)
            container.destroy()
            return 2
        try:
            container.spin(stop)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            container.finish()
        code = container.exit_code()
        failure = container.failure or next(
            (f"{c.full_name}: {c.failure}" for c in container.components if c.exit_code and c.failure), None)
        if failure is not None:
            print(f"{prog}: {failure}", file=sys.stderr, flush=True)
        container.destroy()
        return code
    finally:
        rclpy.try_shutdown()
