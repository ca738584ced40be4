"""The recorder: every topic of the graph, as raw CDR, into one MCAP file in rosbag2's convention.

Known topics are subscribed before anything else starts (reliable, KEEP_ALL, the durability
their publishers offer per ``fxts_ros.qos``); any other topic is picked up by polling the graph
a few times a second, with a QoS compatible with what its publishers offer. The receive loop
takes raw messages from every subscription until none is left, and only then blocks in a wait
set, so it costs nothing while the graph is idle and never lets a backlog grow. While traffic
flows it polls every ``poll_s`` instead of waking once per message: a wake-up costs more than
taking a whole batch, and on two cores the recorder must not starve the lockstep loop. Nothing is
decoded: the CDR bytes go straight into MCAP chunks.

A topic gets a second subscription when a publisher appears that offers less than its
subscription asks (best effort, volatile). The stricter one is kept for as long as the topic
lives: a best-effort reader may drop a reliable publisher's messages under load, so replacing it
would lose data. Both receive the reliable publishers' messages; each is written once, keyed by
(source timestamp, publication sequence number), as the subscription that hands it over first
took it, so the log (receive) times of one publisher's messages need not follow their publication
order. Keys are forgotten once their source time is ``DEDUPE_WINDOW_NS`` behind the newest one
(the two copies are taken within one drain round, milliseconds apart), which bounds the memory.

On SIGINT/SIGTERM it keeps taking until every subscription has been idle for ``drain_idle_s``,
then finalises the file (summary with statistics) and writes its counts to the status file.
Idle is not enough while a node's final ``/diagnostics`` (``published:<topic>`` counts) promise
more than was recorded and that topic still has a publisher: a reliable writer resends what a
lagging reader missed only at its next heartbeat, which can leave the reader idle for longer than
``drain_idle_s`` (all processes get SIGTERM together when the launcher dies). Then it waits up to
``owed_wait_s``, as long as the nodes wait for acknowledgements, and says what stayed missing.

Parameters: ``out`` (MCAP path, required), ``status_file`` (JSON progress, optional),
``graph_poll_s`` (0.25), ``drain_idle_s`` (0.5), ``owed_wait_s`` (10), ``chunk_size`` (bytes,
4 MiB), ``poll_s`` (0.001).
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from fxts_bringup import bagqos, msgdefs
from fxts_ros import diagnostics, node_main, qos, topics
from fxts_ros.diagnostic_keys import FINAL, published_counts

LIBRARY = "fxts_recorder 0.1 (mcap python)"
OVERLAP_S = 0.5
"""After a re-subscription: how long both subscriptions receive once the new one has matched
every publisher (a publisher may learn of the new reader a little after the reader learns of it)."""
OVERLAP_MAX_S = 10.0
"""The old subscription goes after this long even if the new one never matched every publisher."""
DEDUPE_MARGIN_NS = 1_000_000_000
DEDUPE_WINDOW_NS = 5_000_000_000  # keys older than this behind the newest are forgotten
DEDUPE_PRUNE_AT = 200_000  # prune the key set when it grows past this many keys
"""The written keys are dropped once the new subscription delivers a message this much newer
(source time) than the newest the old one wrote: every copy it could still hold is older."""


def known_topics() -> dict[str, tuple[str, DurabilityPolicy]]:
    """Topics subscribed up front: ``{absolute name: (type, durability their publishers offer)}``."""

    def absolute(name: str) -> str:
        return name if name.startswith("/") else "/" + name

    return {
        absolute(topics.STATE): ("fxts_msgs/msg/SegwayState", qos.STREAM.durability),
        absolute(topics.VOLTAGE): ("fxts_msgs/msg/VoltageCommand", qos.STREAM.durability),
        absolute(topics.CONTROLLER_STATUS): ("fxts_msgs/msg/ControllerStatus", qos.STREAM.durability),
        absolute(topics.REFERENCE): ("fxts_msgs/msg/PlannerReference", qos.REFERENCE.durability),
        topics.CLOCK: ("rosgraph_msgs/msg/Clock", qos.STREAM.durability),
        topics.DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", qos.DIAGNOSTICS.durability),
        "/rosout": ("rcl_interfaces/msg/Log", DurabilityPolicy.TRANSIENT_LOCAL),
        "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", DurabilityPolicy.VOLATILE),
    }


def import_type(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


@dataclass
class _Topic:
    name: str
    type_name: str
    sub: Any
    reliability: ReliabilityPolicy
    durability: DurabilityPolicy
    channel_id: int | None = None
    count: int = 0
    retired: list[Any] = field(default_factory=list)
    """Subscriptions replaced by ``sub`` that still receive until the new one has matched."""
    written: set[tuple[int, int]] | None = None
    """(source timestamp, publication sequence number) of what was written since a re-subscription;
    None when there is nothing to de-duplicate."""
    resubscribed_at: float = 0.0
    matched_at: float | None = None
    retired_newest_ns: int | None = None
    """Once the retired subscriptions are gone: the newest source timestamp written while more than
    one subscription received (set until then: None)."""

    def subscriptions(self) -> list[Any]:
        return [*self.retired, self.sub]


class Recorder(Node):
    """Subscribes raw to everything and appends to an MCAP writer."""

    def __init__(self) -> None:
        super().__init__("fxts_recorder", start_parameter_services=False)
        out = self.declare_parameter("out", "").value
        if not out:
            msg = "parameter 'out' (path of the MCAP file to write) is required"
            raise ValueError(msg)
        self._status_path = self.declare_parameter("status_file", "").value
        self._graph_poll_s = float(self.declare_parameter("graph_poll_s", 0.25).value)
        self._drain_idle_s = float(self.declare_parameter("drain_idle_s", 0.5).value)
        self._owed_wait_s = float(self.declare_parameter("owed_wait_s", diagnostics.ACK_TIMEOUT_S).value)
        self._promised: dict[str, dict[str, int]] = {}  # node status name -> its final publish counts
        chunk_size = int(self.declare_parameter("chunk_size", 4 << 20).value)
        self._poll_s = float(self.declare_parameter("poll_s", 0.001).value)
        self._depth = int(self.declare_parameter("depth", 0).value)
        self._idle_polls = 0
        self._path = Path(out)
        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self._path, "wb")  # noqa: SIM115 - closed in finish()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._skipped: dict[str, str] = {}
        self._waitset: Any = None
        self._latest_clock_ns: int | None = None
        self._clock_topic = topics.CLOCK
        self._t_start = time.monotonic()
        self._finished = False
        for name, (type_name, durability) in known_topics().items():
            self._subscribe(name, type_name, ReliabilityPolicy.RELIABLE, durability)
        self._write_status(state="ready")

    # --- subscriptions ---------------------------------------------------------------------

    def _subscribe(
        self, name: str, type_name: str, reliability: ReliabilityPolicy, durability: DurabilityPolicy
    ) -> None:
        try:
            cls = import_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            if name not in self._skipped:
                self._skipped[name] = f"{type_name}: {exc}"
                self.get_logger().warning(f"not recording {name}: cannot import {type_name} ({exc})")
            return
        if self._depth > 0:
            profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth, reliability=reliability,
                                 durability=durability)
        else:
            profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliability, durability=durability)
        sub = self.create_subscription(cls, name, lambda _msg: None, profile, raw=True)
        old = self._topics.get(name)
        if old is None:
            self._topics[name] = _Topic(name, type_name, sub, reliability, durability)
        else:
            # Both receive until the new one has matched every publisher (see _retire); from now
            # on every written message is keyed, so the copy the other subscription takes is skipped.
            old.retired.append(old.sub)
            old.sub, old.reliability, old.durability = sub, reliability, durability
            if old.written is None:
                old.written = set()
            old.resubscribed_at, old.matched_at, old.retired_newest_ns = time.monotonic(), None, None
        self._waitset = None

    def _retire(self, topic: _Topic, publishers: int) -> None:
        """Drop the replaced subscriptions once the new one has matched every publisher.

        A replaced subscription that is stricter than the new one in reliability is never dropped
        (see the module docstring): only durability-only replacements are retired.
        """
        if any(old.qos_profile.reliability == ReliabilityPolicy.RELIABLE for old in topic.retired) and (
            topic.reliability != ReliabilityPolicy.RELIABLE
        ):
            return
        now = time.monotonic()
        if topic.matched_at is None and topic.sub.get_publisher_count() >= publishers:
            topic.matched_at = now
        overlap_done = topic.matched_at is not None and now - topic.matched_at >= OVERLAP_S
        if not (overlap_done or now - topic.resubscribed_at >= OVERLAP_MAX_S):
            return
        for old in topic.retired:
            self._take(topic, old, 1 << 62)  # everything it still holds, before it goes
        newest = max((key[0] for key in topic.written or ()), default=0)
        for old in topic.retired:
            self.destroy_subscription(old)
        topic.retired.clear()
        topic.retired_newest_ns = newest
        self._waitset = None

    def poll_graph(self) -> None:
        """Subscribe to new topics; re-subscribe where a publisher's offer is incompatible."""
        for name, types in self.get_topic_names_and_types():
            if len(types) != 1 or name in self._skipped:
                continue
            infos = self.get_publishers_info_by_topic(name)
            topic = self._topics.get(name)
            if topic is not None and topic.retired:
                self._retire(topic, len(infos))
            if not infos:
                continue
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            reliability = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
            durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
            if topic is None:
                self._subscribe(name, types[0], reliability, durability)
                continue
            too_strict = (
                topic.reliability == ReliabilityPolicy.RELIABLE and not reliable
            ) or (topic.durability == DurabilityPolicy.TRANSIENT_LOCAL and not latched)
            if too_strict:
                self.get_logger().info(f"{name}: a publisher offers less; re-subscribing compatibly")
                self._subscribe(name, topic.type_name, reliability, durability)

    # --- writing ----------------------------------------------------------------------------

    def _channel(self, topic: _Topic) -> int:
        schema_id = self._schemas.get(topic.type_name)
        if schema_id is None:
            text = msgdefs.schema_text(topic.type_name)
            schema_id = self._writer.register_schema(topic.type_name, "ros2msg", text.encode())
            self._schemas[topic.type_name] = schema_id
        offered = bagqos.dump(i.qos_profile for i in self.get_publishers_info_by_topic(topic.name))
        topic.channel_id = self._writer.register_channel(
            topic=topic.name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": offered},
        )
        return topic.channel_id

    def _drain_one(self, topic: _Topic, limit: int = 2000) -> int:
        if topic.retired:
            return sum(self._take(topic, sub, limit) for sub in topic.subscriptions())
        return self._take(topic, topic.sub, limit)

    def _take(self, topic: _Topic, sub: Any, limit: int) -> int:
        """Write up to ``limit`` messages waiting on ``sub``; return how many were taken."""
        take = sub.handle.take_message
        cls = sub.msg_type
        add = self._writer.add_message
        channel = topic.channel_id
        written = topic.written
        # Only after the retired subscriptions are gone: a newer message ends the de-duplication.
        dedupe_end = None if topic.retired_newest_ns is None else topic.retired_newest_ns + DEDUPE_MARGIN_NS
        is_diagnostics, is_clock = topic.name == topics.DIAGNOSTICS, topic.name == self._clock_topic
        n = taken = 0
        while taken < limit:
            got = take(cls, True)
            if got is None:
                break
            taken += 1
            data, info = got
            source = info["source_timestamp"]
            if written is not None and source:
                key = (source, info["publication_sequence_number"])
                if key in written:
                    continue  # the other subscription's copy was written already
                if dedupe_end is None:
                    written.add(key)
                    if len(written) > DEDUPE_PRUNE_AT:
                        horizon = max(k[0] for k in written) - DEDUPE_WINDOW_NS
                        topic.written = written = {k for k in written if k[0] >= horizon}
                elif source > dedupe_end:
                    topic.written = written = None
            if channel is None:
                channel = self._channel(topic)
            recv = info["received_timestamp"]
            add(channel, log_time=recv, data=data, publish_time=source or recv,
                sequence=(info["publication_sequence_number"] or 0) & 0xFFFFFFFF)
            n += 1
            if is_diagnostics:
                self._note_final_counts(data, cls)
            elif is_clock:
                # rosgraph_msgs/Clock in CDR: 4-byte encapsulation header, int32 sec, uint32 nanosec.
                self._latest_clock_ns = int.from_bytes(data[4:8], "little", signed=True) * 1_000_000_000 + int.from_bytes(data[8:12], "little")
        topic.count += n
        return taken

    def _note_final_counts(self, data: bytes, cls: Any) -> None:
        """Keep the publish counts of a node's final /diagnostics (about 1 Hz: decoding is cheap)."""
        try:
            msg = deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 - a foreign, malformed message must not stop the recording
            return
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if FINAL in values:
                self._promised[st.name] = published_counts(values)

    def owed(self) -> dict[str, int]:
        """Messages the nodes' final diagnostics say they published on a recorded topic, beyond
        what was recorded (foreign publishers only add to the recorded side)."""
        promised: dict[str, int] = {}
        for counts in self._promised.values():
            for name, n in counts.items():
                promised[name] = promised.get(name, 0) + n
        return {name: n - self._topics[name].count for name, n in promised.items()
                if name in self._topics and n > self._topics[name].count}

    def drain(self) -> int:
        """Take everything waiting on every subscription once round; return how many."""
        n = sum(self._drain_one(t) for t in list(self._topics.values()))
        if n:
            self._idle_polls = 0
        return n

    def idle(self) -> None:
        """Nothing was waiting: let a batch accumulate (cheaper than waking per message)."""
        self._idle_polls += 1
        if self._idle_polls > 100:  # idle for about 0.1 s: block until something arrives
            self.wait(0.05)
        else:
            time.sleep(self._poll_s)

    def wait(self, timeout_s: float) -> None:
        """Block until a subscription has data (or ``timeout_s``)."""
        subs = [sub for t in self._topics.values() for sub in t.subscriptions()]
        if self._waitset is None:
            self._waitset = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, self.context.handle)
        ws = self._waitset
        ws.clear_entities()
        for s in subs:
            ws.add_subscription(s.handle)
        ws.wait(int(timeout_s * 1e9))

    # --- status -----------------------------------------------------------------------------

    def counts(self) -> dict[str, int]:
        return {t.name: t.count for t in self._topics.values() if t.count}

    def _write_status(self, state: str) -> None:
        if not self._status_path:
            return
        elapsed = time.monotonic() - self._t_start
        total = sum(t.count for t in self._topics.values())
        status = {
            "state": state,
            "pid": os.getpid(),
            "wall_elapsed_s": elapsed,
            "clock_ns": self._latest_clock_ns,
            "messages": total,
            "counts": self.counts(),
            "subscribed": sorted(self._topics),
            "skipped": self._skipped,
        }
        tmp = f"{self._status_path}.tmp"
        with open(tmp, "w") as f:
            json.dump(status, f)
        os.replace(tmp, self._status_path)

    # --- FxtsNode ---------------------------------------------------------------------------

    def run(self, stop: node_main.StopFlag) -> int:
        next_poll = next_status = time.monotonic()
        while not stop.requested:
            got = self.drain()
            now = time.monotonic()
            if now >= next_poll:
                self.poll_graph()
                next_poll = now + self._graph_poll_s
            if now >= next_status:
                self._write_status(state="recording")
                next_status = now + 0.5
            if not got:
                self.idle()
        # Stop requested: publishers that are shutting down may still be delivering.
        idle_since = time.monotonic()
        give_up = idle_since + self._owed_wait_s
        while True:
            if self.drain():
                idle_since = time.monotonic()
                continue
            now = time.monotonic()
            if now - idle_since >= self._drain_idle_s:
                # Owed by a publisher that is still there (one that exited can send nothing more).
                owed = {t: n for t, n in self.owed().items() if self.count_publishers(t) > 0}
                if not owed:
                    break
                if now > give_up:
                    print(f"fxts_recorder: stopped with messages still owed after {self._owed_wait_s:g} s: "
                          + ", ".join(f"{t} {n}" for t, n in sorted(owed.items())), file=sys.stderr)
                    break
            self.poll_graph()
            self.wait(0.05)
        return 0

    def finish(self) -> None:
        if self._finished:
            return
        self._finished = True
        self._writer.finish()
        self._file.close()
        elapsed = time.monotonic() - self._t_start
        self._write_status(state="done")
        total = sum(t.count for t in self._topics.values())
        print(f"fxts_recorder: {total} messages on {len(self.counts())} topics in {elapsed:.1f} s -> {self._path}",
              file=sys.stderr)


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main.run(Recorder, args))


if __name__ == "__main__":
    main()
