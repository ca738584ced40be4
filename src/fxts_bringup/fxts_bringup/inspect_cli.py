"""Inspection without a ``ros2`` CLI: ``topics list``, ``echo TOPIC``, ``hz TOPIC`` on one domain."""

from __future__ import annotations

import sys
import time
from collections import deque
from typing import Any

from fxts_bringup.rosenv import Stop, use_domain


def _start(domain_id: int, name: str) -> tuple[Any, Any, Stop]:
    use_domain(domain_id)
    import rclpy  # noqa: PLC0415 - after the domain is set
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    stop = Stop()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy, rclpy.create_node(name, enable_rosout=False, start_parameter_services=False), stop


def _qos_text(q: Any) -> str:
    depth = f"({q.depth})" if q.depth else ""
    return f"{q.reliability.name.lower()}, {q.durability.name.lower()}, {q.history.name.lower()}{depth}"


_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
_NAME_GRACE_S = 5.0


def _unnamed_endpoints(node: Any) -> int:
    """Endpoints discovered before the node that owns them (rmw_fastrtps learns node names from
    its own discovery topic, which can arrive later than the DDS endpoints)."""
    n = 0
    for name, _types in node.get_topic_names_and_types():
        for info in (*node.get_publishers_info_by_topic(name), *node.get_subscriptions_info_by_topic(name)):
            n += info.node_name == _UNKNOWN_NODE
    return n


def topics_list(*, domain_id: int, verbose: bool = False, wait_s: float = 1.0) -> int:
    rclpy, node, stop = _start(domain_id, "fxts_topics")
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and not stop.requested:
            time.sleep(0.05)
        if verbose:  # give endpoints seen without their node a moment to be named
            deadline = time.monotonic() + _NAME_GRACE_S
            while _unnamed_endpoints(node) and time.monotonic() < deadline and not stop.requested:
                time.sleep(0.05)
        for name, types in sorted(node.get_topic_names_and_types()):
            if not verbose:
                print(f"{name} [{', '.join(types)}]")
                continue
            pubs = node.get_publishers_info_by_topic(name)
            subs = node.get_subscriptions_info_by_topic(name)
            print(f"{name} [{', '.join(types)}]  publishers: {len(pubs)}  subscribers: {len(subs)}")
            for kind, infos in (("pub", pubs), ("sub", subs)):
                for i in infos:
                    if i.node_name != "fxts_topics":
                        print(f"    {kind} {i.node_namespace.rstrip('/')}/{i.node_name}: {_qos_text(i.qos_profile)}")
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


def _yaml(msg: Any) -> str:
    import yaml  # noqa: PLC0415

    return yaml.safe_dump(to_plain(msg), sort_keys=False, default_flow_style=None, width=100).rstrip()


def _wait_for_topic(node: Any, topic: str, stop: Stop, timeout_s: float) -> tuple[str, list[Any]] | None:
    start = time.monotonic()
    while not stop.requested:
        for name, types in node.get_topic_names_and_types():
            if name == topic:
                infos = node.get_publishers_info_by_topic(topic)
                if infos:
                    return types[0], infos
        if timeout_s and time.monotonic() - start > timeout_s:
            return None
        time.sleep(0.05)
    return None


def _compatible_qos(infos: list[Any]) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _resolve(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def echo(topic: str, *, domain_id: int, count: int = 0, timeout_s: float = 0.0) -> int:
    from fxts_bringup.recorder_node import import_type  # noqa: PLC0415

    topic = _resolve(topic)
    rclpy, node, stop = _start(domain_id, "fxts_echo")
    try:
        found = _wait_for_topic(node, topic, stop, timeout_s)
        if found is None:
            if not stop.requested:
                print(f"launch.py echo: no publisher of {topic} on domain {domain_id} within {timeout_s:g} s",
                      file=sys.stderr)
            return 1 if not stop.requested else 0
        type_name, infos = found
        cls = import_type(type_name)
        # The subscription's callback keeps every message: spin_once dispatches what it takes, so
        # a no-op callback would silently drop each message that arrives while it waits.
        received: deque[Any] = deque()
        node.create_subscription(cls, topic, lambda m: received.append(m), _compatible_qos(infos))
        seen = 0
        start = time.monotonic()
        while not stop.requested and (not count or seen < count):
            if not received:
                if timeout_s and time.monotonic() - start > timeout_s:
                    break
                rclpy.spin_once(node, timeout_sec=0.05)
                continue
            print(_yaml(received.popleft()))
            print("---", flush=True)
            seen += 1
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def hz(topic: str, *, domain_id: int, window_s: float = 1.0, duration_s: float = 0.0) -> int:
    from fxts_bringup.recorder_node import import_type  # noqa: PLC0415

    topic = _resolve(topic)
    rclpy, node, stop = _start(domain_id, "fxts_hz")
    try:
        found = _wait_for_topic(node, topic, stop, duration_s)
        if found is None:
            if not stop.requested:
                print(f"launch.py hz: no publisher of {topic} on domain {domain_id}", file=sys.stderr)
            return 1 if not stop.requested else 0
        type_name, infos = found
        cls = import_type(type_name)
        sub = node.create_subscription(cls, topic, lambda _m: None, _compatible_qos(infos), raw=True)
        take = sub.handle.take_message
        stamps: deque[int] = deque()
        total = 0
        start = time.monotonic()
        next_print = start + 1.0
        print(f"[hz] {topic} [{type_name}] on domain {domain_id}", flush=True)
        while not stop.requested:
            got = take(cls, True)
            now = time.monotonic()
            if got is not None:
                stamps.append(got[1]["received_timestamp"])
                total += 1
            else:
                time.sleep(0.0005)
            if now >= next_print:
                cut = time.time_ns() - int(window_s * 1e9)
                while stamps and stamps[0] < cut:
                    stamps.popleft()
                n = len(stamps)
                rate = (n - 1) / ((stamps[-1] - stamps[0]) / 1e9) if n > 1 and stamps[-1] > stamps[0] else 0.0
                print(f"average rate: {rate:.1f} Hz   ({n} messages in the last {window_s:g} s, {total} in all)",
                      flush=True)
                next_print = now + 1.0
            if duration_s and now - start > duration_s:
                break
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
