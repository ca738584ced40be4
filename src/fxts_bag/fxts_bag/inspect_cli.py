"""Inspection without a ``ros2`` CLI: ``topics list``, ``echo TOPIC``, ``hz TOPIC`` on one domain."""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from typing import Any

from fxts_bag.rosenv import Stop, use_domain


def _start(domain_id: int, name: str) -> tuple[Any, Any, Stop]:
    use_domain(domain_id)
    import rclpy  # noqa: PLC0415 - after the domain is set
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    stop = Stop()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy, rclpy.create_node(name, enable_rosout=False, start_parameter_services=False), stop


def _qos_text(q: Any) -> str:
    # History and depth are a reader's or writer's own: DDS discovery does not announce them
    # (rmw reports them as unknown), so they are left out rather than printed as "unknown".
    return f"{q.reliability.name.lower()}, {q.durability.name.lower()}"


_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
SETTLE_S = 0.75
"""Discovery has settled when the graph has not changed for this long."""
MIN_DISCOVERY_S = 1.0
"""Never list before this (a fresh participant needs a moment to hear the others at all)."""
_SELF = "fxts_topics"


def _graph(node: Any) -> dict[str, tuple[list[str], list[Any], list[Any]]]:
    """``{topic: (types, publishers, subscriptions)}`` without this tool's own endpoints."""
    out = {}
    for name, types in node.get_topic_names_and_types():
        pubs = [i for i in node.get_publishers_info_by_topic(name) if i.node_name != _SELF]
        subs = [i for i in node.get_subscriptions_info_by_topic(name) if i.node_name != _SELF]
        if pubs or subs:
            out[name] = (list(types), pubs, subs)
    return out


def _fingerprint(graph: dict[str, tuple[list[str], list[Any], list[Any]]]) -> tuple:
    def ends(infos: list[Any]) -> tuple:
        return tuple(sorted((i.node_namespace, i.node_name, _qos_text(i.qos_profile)) for i in infos))

    return tuple(sorted((n, tuple(t), ends(p), ends(s)) for n, (t, p, s) in graph.items()))


def _settled_graph(node: Any, stop: Stop, wait_s: float, expect: str | None = None) -> tuple[dict, bool]:
    """The graph once discovery has settled (unchanged for SETTLE_S, every endpoint's node named,
    the node ``expect`` among them when given), or as it is after ``wait_s``; and whether it settled."""
    start = time.monotonic()
    last, since = None, start
    while not stop.requested:
        graph = _graph(node)
        now = time.monotonic()
        mark = _fingerprint(graph)
        if mark != last:
            last, since = mark, now
        named = all(i.node_name != _UNKNOWN_NODE for _t, p, s in graph.values() for i in (*p, *s))
        if expect is not None:
            named = named and any(f"{i.node_namespace.rstrip('/')}/{i.node_name}" == expect
                                  for _t, p, s in graph.values() for i in (*p, *s))
        # An empty graph is not settled: a fresh participant can take over a second to hear any.
        if graph and now - start >= MIN_DISCOVERY_S and now - since >= SETTLE_S and named:
            return graph, True
        if now - start >= wait_s:
            return graph, False
        time.sleep(0.05)
    return _graph(node), False


def topics_list(*, domain_id: int, verbose: bool = False, wait_s: float = 10.0, expect: str | None = None) -> int:
    """``launch.py topics list``: the settled graph (with ``expect``, a node it must hold: the live
    run's recorder)."""
    rclpy, node, stop = _start(domain_id, _SELF)
    try:
        graph, settled = _settled_graph(node, stop, wait_s, expect)
        if not graph and not stop.requested:
            print(f"launch.py topics: nothing discovered on domain {domain_id} within {wait_s:g} s (--wait)",
                  file=sys.stderr)
        elif not settled and not stop.requested:
            print(f"launch.py topics: discovery was still changing after {wait_s:g} s (--wait); "
                  "this list may be incomplete", file=sys.stderr)
        for name, (types, pubs, subs) in sorted(graph.items()):
            if not verbose:
                print(f"{name} [{', '.join(types)}]")
                continue
            print(f"{name} [{', '.join(types)}]  publishers: {len(pubs)}  subscribers: {len(subs)}")
            for kind, infos in (("pub", pubs), ("sub", subs)):
                for i in infos:
                    who = ("(node not named yet)" if i.node_name == _UNKNOWN_NODE
                           else f"{i.node_namespace.rstrip('/')}/{i.node_name}")
                    print(f"    {kind} {who}: {_qos_text(i.qos_profile)}")
        if verbose and graph:
            print("(QoS as DDS discovery announces it: reliability, durability; history and depth are not "
                  "announced. Nodes composed in one process subscribe to each other in-process, which DDS "
                  "does not list.)")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def to_plain(msg: Any) -> Any:
    """A message as plain Python values (dicts, lists, numbers, strings)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, "tolist"):
        items = msg.tolist() if hasattr(msg, "tolist") else msg
        return [to_plain(v) for v in items]
    if isinstance(msg, bytes):
        return list(msg)
    return msg


TRUNCATE_LENGTH = 16
"""Arrays, strings and bytes longer than this are shortened by ``echo`` unless ``--full-length``
(``ros2 topic echo``'s default is 128: a plan's ``plan_z`` of 44 numbers would still fill the screen)."""


def shorten(value: Any, length: int | None) -> Any:
    """``value`` (plain data) with every list longer than ``length`` cut to its first ``length``
    items and ``'...'``, every longer string cut to ``length`` characters and ``'...'`` (as
    ``ros2 topic echo`` does); ``length`` None keeps everything."""
    if length is None:
        return value
    if isinstance(value, dict):
        return {k: shorten(v, length) for k, v in value.items()}
    if isinstance(value, list):
        head = [shorten(v, length) for v in value[:length]]
        return [*head, "..."] if len(value) > length else head
    if isinstance(value, str) and len(value) > length:
        return value[:length] + "..."
    return value


def field_path(cls: Any, path: str) -> list[str]:
    """``path`` (``z_target``, ``header.stamp.sec``) as field names of ``cls``; ValueError naming
    the first one that is not there, with the nearest and the fields there are."""
    import difflib  # noqa: PLC0415

    from fxts_bag.recorded_topics import import_type  # noqa: PLC0415

    names = [p for p in path.split(".") if p]
    if not names:
        msg = f"--field {path!r}: give a field name, e.g. header.stamp"
        raise ValueError(msg)
    here, kind = cls, cls.__name__
    for depth, name in enumerate(names):
        fields = here.get_fields_and_field_types() if here is not None else {}
        if name not in fields:
            close = difflib.get_close_matches(name, list(fields), n=1, cutoff=0.6)
            near = f" (did you mean {close[0]!r}?)" if close else ""
            where = ".".join(names[:depth]) or kind
            have = f": its fields are {', '.join(fields)}" if fields else " (it has no fields)"
            msg = f"--field {path!r}: {where} has no field {name!r}{near}{have}"
            raise ValueError(msg)
        type_text = fields[name]
        here = None
        if "/" in type_text and not type_text.startswith(("sequence<", "string")) and "[" not in type_text:
            pkg, _, typ = type_text.partition("/")
            try:
                here = import_type(f"{pkg}/msg/{typ}")
            except (ImportError, AttributeError, ValueError):
                here = None
    return names


def _yaml(msg: Any, *, field: list[str] | None = None, length: int | None = TRUNCATE_LENGTH) -> str:
    import yaml  # noqa: PLC0415

    for name in field or ():
        msg = getattr(msg, name)
    # libyaml's dumper when there is one: the same text, at a quarter of the pure-Python cost.
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return yaml.dump(shorten(to_plain(msg), length), Dumper=dumper, sort_keys=False, default_flow_style=None,
                     width=100).rstrip().removesuffix("\n...")


def _wait_for_topic(node: Any, topic: str, stop: Stop, timeout_s: float, tool: str,
                    domain_id: int, *, started: float | None = None) -> tuple[str, list[Any]] | None:
    """The topic's type and publishers once it has one; says once on stderr that it waits (as
    ``ros2 topic echo`` does), and gives up ``timeout_s`` (0: never) after ``started`` (default: now)."""
    waiting_since = time.monotonic()
    start = waiting_since if started is None else started
    said = False
    while not stop.requested:
        infos = node.get_publishers_info_by_topic(topic)
        if infos:
            types = dict(node.get_topic_names_and_types()).get(topic)
            if types:
                return types[0], infos
        now = time.monotonic()
        if not said and now - waiting_since >= 1.0:
            bound = f"up to {timeout_s:g} s" if timeout_s else "Ctrl-C to stop"
            print(f"[{tool}] waiting for a publisher on {topic} (domain {domain_id}; {bound}) ...",
                  file=sys.stderr, flush=True)
            said = True
        if timeout_s and now - start > timeout_s:
            if not said:
                print(f"[{tool}] waiting for a publisher on {topic} (domain {domain_id}; up to {timeout_s:g} s) ...",
                      file=sys.stderr)
            # Not "none exists": DDS may not have discovered it yet (seconds on a busy machine; the
            # bound counts from the command's start).
            print(f"launch.py {tool}: no publisher of {topic} discovered on domain {domain_id} within "
                  f"{timeout_s:g} s", file=sys.stderr)
            return None
        time.sleep(0.05)
    return None


def _subscription_qos(infos: list[Any], *, history: bool) -> Any:
    """Reliable when every publisher is; VOLATILE (live data only, as ``ros2 topic echo``) unless
    ``history`` asks for what TRANSIENT_LOCAL publishers have stored."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=LIVE_DEPTH if not history else HISTORY_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if history and latched else DurabilityPolicy.VOLATILE,
    )


LIVE_DEPTH = 100
"""Messages a tool's subscription queues (``ros2 topic echo``'s default depth)."""
HISTORY_DEPTH = 20000
"""With ``--history``: as deep as the graph's deepest publisher (fxts_ros.qos.STREAM_DEPTH)."""


def _resolve(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


HISTORY_SETTLE_S = 0.5
"""With ``--history``: the stored messages have all come once none came for this long (or a live one came)."""
HISTORY_FIRST_S = 5.0
"""With ``--history``: how long the first stored message may take (the publisher must match echo first)."""


PUBLISHER_LOOK_S = 1.0
"""How often an idle ``echo`` looks whether its topic still has a publisher."""


def echo(topic: str, *, domain_id: int, count: int = 0, timeout_s: float = 0.0, history: bool = False,
         field: str | None = None, full_length: bool = False, truncate_length: int = TRUNCATE_LENGTH,
         started: float | None = None) -> int:
    """Print ``topic``'s messages as YAML (``field``: one field, dotted; arrays and strings longer
    than ``truncate_length`` shortened unless ``full_length``). ``history``: first what the
    TRANSIENT_LOCAL publishers stored before echo joined, oldest first; with ``count`` N, only the
    newest N of them (``count`` 1: the newest stored message), then live ones up to N in all."""
    from fxts_bag.recorded_topics import import_type  # noqa: PLC0415

    start = time.monotonic() if started is None else started
    topic = _resolve(topic)
    rclpy, node, stop = _start(domain_id, "fxts_echo")
    try:
        found = _wait_for_topic(node, topic, stop, timeout_s, "echo", domain_id, started=start)
        if found is None:
            return 1 if not stop.requested else 0
        type_name, infos = found
        cls = import_type(type_name)
        try:
            path = field_path(cls, field) if field else None
        except ValueError as exc:
            print(f"launch.py echo: {exc} ({type_name})", file=sys.stderr)
            return 2
        length = None if full_length else truncate_length
        sub = node.create_subscription(cls, topic, lambda _m: None, _subscription_qos(infos, history=history))
        take = sub.handle.take_message
        joined_ns = time.time_ns()
        seen = 0

        def show(msg: Any) -> None:
            nonlocal seen
            print(_yaml(msg, field=path, length=length))
            print("---", flush=True)
            seen += 1

        def timed_out() -> bool:
            return bool(timeout_s) and time.monotonic() - start > timeout_s

        pending: Any = None
        if history:
            # The stored messages come first, oldest first: each was published before echo joined.
            stored: deque[Any] = deque(maxlen=count or None)
            quiet_since, quiet_s = time.monotonic(), HISTORY_FIRST_S
            while not stop.requested and not timed_out():
                got = take(cls, False)
                if got is None:
                    if time.monotonic() - quiet_since > quiet_s:
                        break
                    time.sleep(0.001)
                    continue
                quiet_since, quiet_s = time.monotonic(), HISTORY_SETTLE_S
                msg, info = got
                if info.get("source_timestamp", 0) >= joined_ns:
                    pending = msg  # live: the history is over
                    break
                if count:
                    stored.append(msg)
                else:
                    show(msg)
            for msg in stored:
                show(msg)
        if pending is not None and (not count or seen < count):
            show(pending)
        next_look, said_gone = time.monotonic() + PUBLISHER_LOOK_S, False
        while not stop.requested and (not count or seen < count) and not timed_out():
            got = take(cls, False)
            if got is None:
                now = time.monotonic()
                if now >= next_look:  # a run that ended takes its publishers along: say so
                    next_look = now + PUBLISHER_LOOK_S
                    gone = sub.get_publisher_count() == 0
                    if gone and count:
                        print(f"launch.py echo: the publisher of {topic} left the graph after {seen} of {count} "
                              "messages", file=sys.stderr, flush=True)
                        return 1
                    if gone and not said_gone:
                        print(f"[echo] no publisher of {topic} now (it left the graph); waiting for one",
                              file=sys.stderr, flush=True)
                    said_gone = gone
                time.sleep(0.001)
                continue
            show(got[0])
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class Losses:
    """Messages lost between those received, counted from the numbers they carry.

    A stream's own counter tells what never arrived, wherever it was lost (the publisher's
    outside-delivery queue, DDS, this tool): ``step`` right after the header (every state,
    command and status), else ``period`` (plans), else ``step``, else DDS's publication sequence
    number, one count per publisher.
    """

    def __init__(self) -> None:
        self.last: dict[Any, int] = {}
        self.lost = 0
        self.received = 0

    def add(self, key: Any, number: int | None) -> int:
        """Count one message numbered ``number`` of stream ``key``; returns how many it shows lost."""
        self.received += 1
        if number is None:
            return 0
        last = self.last.get(key)
        gap = 0
        if last is None or number > last:
            if last is not None:
                gap = number - last - 1
            self.last[key] = number
        self.lost += gap
        return gap


def _step_reader(cls: Any) -> Any:
    """``f(raw CDR, info) -> (stream, number)`` for the messages of ``cls`` (see :class:`Losses`)."""
    from rclpy.serialization import deserialize_message  # noqa: PLC0415

    fields = list(cls.get_fields_and_field_types().items())
    names = [f for f, _t in fields]
    if len(fields) >= 2 and fields[0] == ("header", "std_msgs/Header") and fields[1] == ("step", "uint64"):
        def header_then_step(data: bytes, _info: dict) -> tuple[Any, int]:
            # CDR after the 4-byte encapsulation: stamp (8 bytes), frame_id (uint32 length with
            # its NUL, then the bytes), then the uint64 step, aligned to 8 from the body's start.
            at = 12 + int.from_bytes(data[12:16], "little")
            at += -at % 8
            return None, int.from_bytes(data[4 + at:12 + at], "little")

        return header_then_step
    # A plan carries the step it was made from (a period's worth apart): its own counter is the period.
    for name in ("period", "step"):
        if name in names:
            def by_field(data: bytes, _info: dict, name: str = name) -> tuple[Any, int]:
                return None, int(getattr(deserialize_message(data, cls), name))

            return by_field

    def by_sequence(_data: bytes, info: dict) -> tuple[Any, int | None]:
        number = info.get("publication_sequence_number")
        key = bytes(info.get("publisher_gid", b"")) if "publisher_gid" in info else None
        return key, (int(number) if number else None)

    return by_sequence


def _periods_text(stamps: deque[int]) -> str:
    """min, max and standard deviation of the periods between ``stamps`` (ns), as ``ros2 topic hz``."""
    import numpy as np  # noqa: PLC0415

    if len(stamps) < 3:
        return f"\tmin: - max: - std dev: -  window: {len(stamps)}"
    dt = np.diff(np.fromiter(stamps, dtype=np.int64, count=len(stamps))) / 1e9
    return (f"\tmin: {_s(dt.min())} max: {_s(dt.max())} std dev: {_s(dt.std())}  window: {len(stamps)}")


def _s(seconds: float) -> str:
    return f"{seconds * 1e3:.3f}ms"  # 10 kHz streams: 0.100ms, where ros2 topic hz's seconds show 0.000s


def _lost_text(lost: int, received: int) -> str:
    return f"{lost} lost ({lost / (lost + received):.1%})" if lost else "none lost"


def hz(topic: str, *, domain_id: int, window_s: float = 1.0, duration_s: float = 0.0,
       started: float | None = None) -> int:
    """Print the rate of ``topic`` once a second; ``duration_s`` (0: never) counts from ``started``
    (``time.monotonic()`` when the command began: start-up and the wait for a publisher included)."""
    from fxts_bag.recorded_topics import import_type  # noqa: PLC0415

    start = time.monotonic() if started is None else started
    topic = _resolve(topic)
    rclpy, node, stop = _start(domain_id, "fxts_hz")
    try:
        found = _wait_for_topic(node, topic, stop, duration_s, "hz", domain_id, started=start)
        if found is None:
            return 1 if not stop.requested else 0
        type_name, infos = found
        cls = import_type(type_name)
        # Live data only: a TRANSIENT_LOCAL publisher's stored history, delivered in a burst on
        # joining, would read as thousands of Hz in the first second.
        sub = node.create_subscription(cls, topic, lambda _m: None, _subscription_qos(infos, history=False),
                                       raw=True)
        take = sub.handle.take_message
        number_of = _step_reader(cls)
        stamps: deque[int] = deque()
        gaps: deque[tuple[int, int]] = deque()  # (received ns, messages lost just before it)
        losses = Losses()
        deadline = start + duration_s if duration_s else math.inf
        next_print = time.monotonic() + 1.0
        printed = False
        first_ns = last_ns = 0
        print(f"[hz] {topic} [{type_name}] on domain {domain_id}", flush=True)
        while not stop.requested:
            got = take(cls, True)
            now = time.monotonic()
            if got is not None:
                received = got[1]["received_timestamp"]
                first_ns = first_ns or received
                last_ns = received
                stamps.append(received)
                key, number = number_of(got[0], got[1])
                gap = losses.add(key, number)
                if gap:
                    gaps.append((received, gap))
            else:
                time.sleep(0.0005)
            if now >= next_print:
                cut = time.time_ns() - int(window_s * 1e9)
                while stamps and stamps[0] < cut:
                    stamps.popleft()
                while gaps and gaps[0][0] < cut:
                    gaps.popleft()
                n = len(stamps)
                rate = (n - 1) / ((stamps[-1] - stamps[0]) / 1e9) if n > 1 and stamps[-1] > stamps[0] else 0.0
                lost = sum(g for _t, g in gaps)
                print(f"average rate: {rate:.1f} Hz   ({n} messages in the last {window_s:g} s, "
                      f"{_lost_text(lost, n)}; {losses.received} in all, {_lost_text(losses.lost, losses.received)})",
                      flush=True)
                print(_periods_text(stamps), flush=True)
                printed = True
                next_print = now + 1.0
            if now >= deadline:
                break
        if not printed and not stop.requested:  # --duration ended before the first window
            if not losses.received:
                print(f"[hz] no message of {topic} arrived before --duration {duration_s:g} s ended "
                      "(start-up and discovery included)", file=sys.stderr, flush=True)
                return 1
            n = losses.received
            rate = (n - 1) / ((last_ns - first_ns) / 1e9) if n > 1 and last_ns > first_ns else 0.0
            print(f"average rate: {rate:.1f} Hz   ({n} messages in {(last_ns - first_ns) / 1e9:.3g} s, all it received "
                  f"before --duration ended; {_lost_text(losses.lost, n)})", flush=True)
        if losses.lost:
            print(f"[hz] lost {losses.lost} of {losses.lost + losses.received} messages "
                  f"({losses.lost / (losses.lost + losses.received):.1%}), by the numbers they carry: not published, "
                  "or dropped on the way to this tool (a lagging outside subscriber of a 10 kHz stream is; a run's "
                  "bag records every message)", flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
