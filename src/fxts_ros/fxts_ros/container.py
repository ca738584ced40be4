"""The container: the host of one process's nodes (load, wire, serve their services).

rclpy has no component container, so this is ours, from rclpy's public pieces. It does what
rclcpp's component manager does and no more:

* **hosts** nodes in one rclpy context, in the order given (the graph's: the recorder first);
* **wires** their streams: in-process where a hosted node publishes the topic
  (:mod:`fxts_ros.intra`), through DDS otherwise, and through DDS too once a publisher outside the
  process appears on an in-process topic (a foreign node, a replay);
* **serves** the nodes' timers and their parameter and lifecycle services when the loop asks
  (:mod:`fxts_ros.services`);
* takes its managed nodes through their lifecycle in the graph's order
  (:mod:`fxts_ros.lifecycle_sequence`), and finishes every node in reverse order of creation.

The loops that drive the nodes are separate: :mod:`fxts_ros.event_loop` (messages and timers) and,
in the process that hosts the plant, :mod:`fxts_ros.step_loop` (the graph's order, step by step).
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.utilities import get_default_context

from fxts_ros import diagnostics, lifecycle_sequence, topics
from fxts_ros.cdr import layout_of
from fxts_ros.component import Component
from fxts_ros.graph import GRAPH, Graph
from fxts_ros.intra import Bus, ComponentError, Outlet, Route
from fxts_ros.managed import ManagedComponent
from fxts_ros.services import ServiceDispatcher

__all__ = ["Container", "DdsInput"]

OUTSIDE_DEPTH = 100
"""DDS history of a publisher whose messages the in-process recorder keeps: outside tools only
read it, and a deep history lets a reliable tool that lags make the writer repair thousands of
samples (measured: the loop ran at a quarter of its speed with one such reader attached)."""


@dataclass
class _Request:
    node: Component
    msg_type: Any
    topic: str
    callback: Callable[[Any], None]
    qos: QoSProfile
    samples: bool
    wanted_cdr: Callable[[bytes], bool] | None = None


class DdsInput(NamedTuple):
    """A hosted node's DDS subscription: what the loop takes from, and whom a failure names."""

    subscription: Any
    handler: Callable[[Any], None]
    owner: str


class Container:
    """Hosts nodes in one rclpy context; see the module docstring."""

    def __init__(self, *, context: Any = None, outside_are_tools: bool = False, graph: Graph = GRAPH) -> None:
        self.context = context if context is not None else get_default_context()
        self.bus = Bus()
        self.graph = graph
        self.outside_are_tools = outside_are_tools
        """True when this process hosts the whole graph, the recorder included: every subscriber
        outside it is then a tool, which may lose its own copies (see :mod:`fxts_ros.intra`);
        otherwise other processes hold graph nodes, which must get everything."""
        self.components: list[Component] = []
        self.services = ServiceDispatcher(self.context)
        self.dds: list[DdsInput] = []
        self.failure: str | None = None
        self._requests: list[_Request] = []
        self._foreign_watch: list[_Request] = []
        self._finished = False

    # -- hosting -----------------------------------------------------------------------------
    def add(self, factory: Callable[..., Component]) -> Component:
        """Create a node with this container as its host (raises ValueError on bad parameters)."""
        node = factory(host=self)
        self.components.append(node)
        if node.serves_executor:
            self.services.add(node)
        return node

    def outlet(self, node: Component, msg_type: Any, topic: str, qos: QoSProfile, *,
               keep_history: bool = False) -> Outlet:
        if self.outside_are_tools and qos.history == HistoryPolicy.KEEP_LAST and qos.depth > OUTSIDE_DEPTH:
            qos = QoSProfile(history=qos.history, depth=OUTSIDE_DEPTH, reliability=qos.reliability,
                             durability=qos.durability)
        return Outlet(self.bus, node.create_publisher(msg_type, topic, qos), owner=node.full_name,
                      keep_history=keep_history, outside_are_tools=self.outside_are_tools)

    def subscribe(self, node: Component, msg_type: Any, topic: str, callback: Callable[[Any], None],
                  qos: QoSProfile, *, samples: bool = False, wanted_cdr: Callable[[bytes], bool] | None = None) -> None:
        samples = samples and layout_of(msg_type) is not None
        self._requests.append(_Request(node, msg_type, node.resolve_topic_name(topic), callback, qos, samples,
                                       wanted_cdr))

    def wire(self) -> None:
        """Route every subscription: in-process where a hosted node publishes it, else DDS."""
        for req in self._requests:
            if self.bus.outlets(req.topic):
                self.bus.add_route(Route(req.topic, req.callback, req.node.full_name), direct=req.samples)
                self._foreign_watch.append(req)
            else:
                self._subscribe_dds(req, req.qos, drop_echoes=False)
        self._requests.clear()
        self._watch_foreign()
        for node in self.components:
            node.on_wired()
        self.bus.refresh()

    def local_dds_subscription(self, topic: str, n: int = 1) -> None:
        self.bus.local_dds[topic] = self.bus.local_dds.get(topic, 0) + n

    def _subscribe_dds(self, req: _Request, profile: QoSProfile, *, drop_echoes: bool) -> None:
        layout = layout_of(req.msg_type)
        if req.wanted_cdr is None and not drop_echoes and layout is None:
            sub = req.node.create_subscription(req.msg_type, req.topic, req.callback, profile)
            self.dds.append(DdsInput(sub, req.callback, req.node.full_name))
            return
        handler = self._raw_handler(req, drop_echoes=drop_echoes)
        sub = req.node.create_subscription(req.msg_type, req.topic, handler, profile, raw=True)
        self.dds.append(DdsInput(sub, handler, req.node.full_name))

    def _watch_foreign(self) -> None:
        """Give in-process subscribers a DDS subscription once a publisher outside appears."""
        if not self._foreign_watch:
            return
        keep: list[_Request] = []
        for req in self._foreign_watch:
            # A count first (one call into rcl); the endpoints' QoS only once there is someone new.
            if req.node.count_publishers(req.topic) <= len(self.bus.outlets(req.topic)):
                keep.append(req)
                continue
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
            self._subscribe_dds(req, profile, drop_echoes=True)
            self.local_dds_subscription(req.topic)
            req.node.get_logger().info(f"a publisher outside this process appeared on {req.topic}: subscribed through DDS too")
        self._foreign_watch = keep

    def _raw_handler(self, req: _Request, *, drop_echoes: bool) -> Callable[[bytes], None]:
        """A raw subscription's handler: the bytes ``req.wanted_cdr`` accepts (all when None) as
        samples or messages for ``req.callback``; with ``drop_echoes``, not this process's own."""
        is_echo, topic, callback = self.bus.is_echo, req.topic, req.callback
        wanted = req.wanted_cdr
        layout = layout_of(req.msg_type)
        if req.samples:
            decode = layout.unpack  # type: ignore[union-attr]
        else:
            msg_type = req.msg_type

            def decode(data: bytes) -> Any:
                return deserialize_message(data, msg_type)

        def handler(data: bytes) -> None:
            # An echo was delivered in-process already.
            if drop_echoes and is_echo(topic, data):
                return
            if wanted is None or wanted(data):
                callback(decode(data))

        return handler

    # -- serving -----------------------------------------------------------------------------
    def serve(self) -> None:
        """Run the nodes' due timers, answer their service requests (parameters, lifecycle), and
        look for publishers outside the process on in-process topics."""
        self.services.serve()
        self._watch_foreign()
        if self.outside_are_tools:
            self.bus.refresh()

    def bring_up(self, *, autostart_only: bool = False) -> str | None:
        """Configure, then activate, the managed nodes (``autostart_only``: those whose
        ``autostart`` parameter is set) in the graph's order. Returns why one refused, or None."""
        managed = {c.get_name(): c for c in self.components
                   if isinstance(c, ManagedComponent) and (c.autostart or not autostart_only)}
        for node in managed.values():
            node.log_refusals = False  # the caller reports the refusal, in one line

        def change(names: Any, transition: str) -> list[str]:
            refused = []
            for name in names:
                node = managed[name]
                if getattr(node, f"trigger_{transition}")() != TransitionCallbackReturn.SUCCESS:
                    refused.append(name)
            return refused

        try:
            refused = lifecycle_sequence.bring_up(list(managed), change, self.graph)
        finally:
            for node in managed.values():
                node.log_refusals = True
        if not refused:
            return None
        name, transition = refused[0]
        return managed[name].refusal or f"{managed[name].full_name}: {transition} refused"

    # -- the end -----------------------------------------------------------------------------
    def fail(self, exc: ComponentError) -> None:
        """A node (or the machinery) raised: remember it; the run ends, every node finishes."""
        if self.failure is None:
            self.failure = str(exc)
        tb = "".join(traceback.format_exception(exc.exc))
        print(f"fxts container: {exc}; stopping every node\n{tb}", file=sys.stderr, flush=True)

    def ended(self) -> bool:
        """A node that ends the run is done (or failed), or every node is."""
        comps = self.components
        return any(c.done and (c.ends_run or c.exit_code) for c in comps) or all(c.done for c in comps)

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
        if self.outside_are_tools:
            # The nodes waited for no outside subscriber; their final statuses must reach those too.
            diagnostics.deliver_to_tools(self.bus.outlets(topics.DIAGNOSTICS))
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
        self.services.close()
        for node in self.components:
            node.destroy_node()
