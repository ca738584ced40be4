"""The recorder: every topic of the graph, as raw CDR, into one MCAP file in rosbag2's convention.

In a container with other nodes it taps the in-process bus: every message a node of its process
publishes reaches it already serialised, with its publish time, and nothing of it goes through
DDS (:mod:`fxts_ros.intra`). Everything else comes through DDS subscriptions, as described here.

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

With ``foxglove_port`` >= 0 it also serves what it records live, over the Foxglove WebSocket
protocol (:mod:`fxts_bag.foxglove_bridge`): every message it writes is offered to the viewer,
after it is written.

Parameters: ``out`` (MCAP path, required), ``status_file`` (JSON progress, optional),
``graph_poll_s`` (0.25), ``drain_idle_s`` (0.5), ``owed_wait_s`` (10), ``chunk_size`` (bytes,
4 MiB), ``poll_s`` (0.001), ``foxglove_port`` (-1: off), ``foxglove_max_hz`` (100).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fxts_bag import bagqos, foxglove_bridge, msgdefs
from fxts_bag.final_counts import FinalCounts
from fxts_bag.own_messages import in_namespace, owner_filter, publishers_in
from fxts_bag.recorded_topics import DdsTopic, LocalTopic, import_type, known_topics
from fxts_ros import cdr, diagnostics, process, topics
from fxts_ros.component import Component
from fxts_ros.host import Host
from fxts_ros.intra import Outlet, Tap
from fxts_ros.params import Param, declare

LIBRARY = "fxts_recorder 0.1 (mcap python)"
OVERLAP_S = 0.5
"""After a re-subscription: how long both subscriptions receive once the new one has matched
every publisher (a publisher may learn of the new reader a little after the reader learns of it)."""
OVERLAP_MAX_S = 10.0
"""The old subscription goes after this long even if the new one never matched every publisher."""
STATUS_PERIOD_S = 0.1
"""How often the status file is rewritten (the launcher's progress and the tests read it; about
0.1 ms a write)."""
IDLE_DRAIN_S = 0.1
"""While idle (blocked on its subscriptions) the recorder still looks this often."""
DEDUPE_MARGIN_NS = 1_000_000_000
DEDUPE_WINDOW_NS = 5_000_000_000  # keys older than this behind the newest are forgotten
DEDUPE_PRUNE_AT = 200_000  # prune the key set when it grows past this many keys
"""The written keys are dropped once the new subscription delivers a message this much newer
(source time) than the newest the old one wrote: every copy it could still hold is older."""


PARAMS = (
    Param("out", "", "Path of the MCAP file to write (required)."),
    Param("status_file", "", "JSON progress file (state, counts, latest /clock), rewritten every 0.1 s; empty: none."),
    Param("graph_poll_s", 0.25, "How often the graph is searched for new topics [s].", min_value=0.01, max_value=60.0),
    Param("drain_idle_s", 0.5, "After the stop: quiet time that ends the recording [s].", min_value=0.0, max_value=60.0),
    Param("owed_wait_s", diagnostics.ACK_TIMEOUT_S,
          "After the stop: how long to wait for messages the nodes' final diagnostics promise [s].",
          min_value=0.0, max_value=600.0),
    Param("chunk_size", 4 << 20, "MCAP chunk size [bytes]: a killed recorder loses at most one.",
          min_value=1024, max_value=1 << 30),
    Param("poll_s", 0.001, "While traffic flows, how often DDS subscriptions are drained [s].",
          min_value=0.0, max_value=1.0),
    Param("depth", 0, "History of the DDS subscriptions; 0: KEEP_ALL.", min_value=0, max_value=1_000_000),
    Param("expect_final", None, "Nodes (full names) whose final diagnostics the end of the recording waits for "
          "(up to owed_wait_s): nodes on other hosts, released by the launcher at the end.",
          type="string_array"),
    Param("foxglove_port", -1, "Serve the recorded topics live on ws://127.0.0.1:PORT (0: a free port; -1: off).",
          min_value=-1, max_value=65535),
    Param("foxglove_max_hz", foxglove_bridge.DEFAULT_MAX_HZ,
          "Live view: messages forwarded per topic and second at most (0: all); the bag keeps every one [Hz].",
          min_value=0.0, max_value=1e6),
)


class Recorder(Component):
    """Subscribes raw to everything (or taps the bus in a container) and appends to an MCAP writer."""

    serves_executor = False  # no timers, no parameter services: nothing for the executor

    def __init__(self, *, host: Host) -> None:
        super().__init__("fxts_recorder", host=host, start_parameter_services=False)
        values = declare(self, PARAMS)
        if not values["out"]:
            msg = "fxts_recorder.out (path of the MCAP file to write) is required"
            raise ValueError(msg)
        self._status_path = values["status_file"]
        self._graph_poll_s = float(values["graph_poll_s"])
        self._drain_idle_s = float(values["drain_idle_s"])
        self._owed_wait_s = float(values["owed_wait_s"])
        self._promised = FinalCounts()
        self._chunk_size = int(values["chunk_size"])
        self._poll_s = float(values["poll_s"])
        self._depth = int(values["depth"])
        self._expect_final = set(values["expect_final"] or ())
        self._idle_polls = 0
        self._path = Path(values["out"])
        self._live_port = int(values["foxglove_port"])
        self._live_max_hz = float(values["foxglove_max_hz"])
        self._live: foxglove_bridge.FoxgloveBridge | None = None
        # The file is opened once the container is wired: a configuration error of a node created
        # later leaves no empty bag behind.
        self._file: Any = None
        self._writer: Any = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, DdsTopic] = {}
        self._local: dict[str, LocalTopic] = {}
        self._skipped: dict[str, str] = {}
        self._latest_clock_ns: int | None = None
        self._clock_topic = topics.CLOCK
        self._namespace = self.get_namespace()
        """The run's namespace: its topics, and on the shared ones its nodes' messages only."""
        self._not_ours = 0
        self._t_start = time.monotonic()
        self._finished = False
        self._bus = host.bus
        self._bus.taps.append(Tap(self._on_local, self.full_name))
        now = time.monotonic()
        self._next_drain = self._next_graph = self._next_status = now
        self._waiting = False

    def on_wired(self) -> None:
        """Open the bag, subscribe the known topics that no node in this process publishes (the
        bus has the others), then say ready: the launcher starts the other processes only then.

        The live view starts first: a port taken meanwhile is a configuration error (exit 2)
        that leaves no bag behind."""
        if self._live_port >= 0:
            self._live = foxglove_bridge.FoxgloveBridge(port=self._live_port, max_hz=self._live_max_hz)
            for name, (type_name, _durability) in known_topics(self._namespace).items():
                self._live.advertise(name, type_name)  # a viewer can subscribe before the first message
            self.get_logger().info(f"live view on {self._live.url} (Foxglove WebSocket)")
        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self._path, "wb")  # noqa: SIM115 - closed in finish()
        self._writer = Writer(self._file, chunk_size=self._chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._add = self._writer.add_message
        for name, (type_name, durability) in known_topics(self._namespace).items():
            if not self._bus.outlets(name):
                self._subscribe(name, type_name, ReliabilityPolicy.RELIABLE, durability)
        self._write_status(state="ready")

    # --- in-process messages -----------------------------------------------------------------

    def _on_local(self, item: tuple[Outlet, bytes, int]) -> None:
        """A message published in this process (serialised once for every reader)."""
        outlet, data, t_ns = item
        topic = self._local.get(outlet.topic)
        if topic is None:
            topic = self._local[outlet.topic] = LocalTopic(outlet.topic, outlet.type_name)
            topic.kind = self._kind(outlet.topic)
        channel = self._channels.get(topic.name)
        if channel is None:
            channel = self._channel(topic.name, topic.type_name)
        self._add(channel, log_time=t_ns, data=data, publish_time=t_ns, sequence=outlet.count & 0xFFFFFFFF)
        topic.count += 1
        if self._live is not None:
            self._live.offer(topic.name, topic.type_name, data, t_ns)
        if topic.kind:
            self._note(topic.kind, data, outlet.msg_type)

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
            self._topics[name] = DdsTopic(name, type_name, sub, reliability, durability)
        else:
            # Both receive until the new one has matched every publisher (see _retire); from now
            # on every written message is keyed, so the copy the other subscription takes is skipped.
            old.retired.append(old.sub)
            old.sub, old.reliability, old.durability = sub, reliability, durability
            if old.written is None:
                old.written = set()
            old.resubscribed_at, old.matched_at, old.retired_newest_ns = time.monotonic(), None, None
        if self._bus.outlets(name):
            self.host.local_dds_subscription(name)

    def _retire(self, topic: DdsTopic, publishers: int) -> None:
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
            if self._bus.outlets(topic.name):
                self.host.local_dds_subscription(topic.name, -1)
        topic.retired.clear()
        topic.retired_newest_ns = newest

    def poll_graph(self) -> None:
        """Subscribe to new topics; re-subscribe where a publisher's offer is incompatible."""
        ns = self._namespace
        for name, types in self.get_topic_names_and_types():
            if len(types) != 1 or name in self._skipped or not in_namespace(name, ns):
                continue
            outlets = self._bus.outlets(name)
            if name not in self._topics and outlets and publishers_in(
                    self.get_publishers_info_by_topic(name), ns) <= len(outlets):
                continue  # published in this process only (in this namespace): the bus delivers it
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

    def _channel(self, name: str, type_name: str) -> int:
        """The MCAP channel of topic ``name`` (one per topic, whoever delivers its messages)."""
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            text = msgdefs.schema_text(type_name)
            schema_id = self._writer.register_schema(type_name, "ros2msg", text.encode())
            self._schemas[type_name] = schema_id
        profiles = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
        if not profiles:  # in-process publishers the graph cache does not list yet
            profiles = [o.qos for o in self._bus.outlets(name)]
        channel = self._channels[name] = self._writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": bagqos.dump(profiles)},
        )
        return channel

    def _drain_one(self, topic: DdsTopic, limit: int = 2000) -> int:
        if topic.retired:
            return sum(self._take(topic, sub, limit) for sub in topic.subscriptions())
        return self._take(topic, topic.sub, limit)

    def _take(self, topic: DdsTopic, sub: Any, limit: int) -> int:
        """Write up to ``limit`` messages waiting on ``sub``; return how many were taken."""
        take = sub.handle.take_message
        cls = sub.msg_type
        add = self._add
        channel = self._channels.get(topic.name)
        written = topic.written
        is_echo = self._bus.is_echo if self._bus.outlets(topic.name) else None
        live = self._live
        # Only after the retired subscriptions are gone: a newer message ends the de-duplication.
        dedupe_end = None if topic.retired_newest_ns is None else topic.retired_newest_ns + DEDUPE_MARGIN_NS
        kind = self._kind(topic.name)
        ours = owner_filter(topic.name, self._namespace, cls)
        n = taken = 0
        while taken < limit:
            got = take(cls, True)
            if got is None:
                break
            taken += 1
            data, info = got
            if is_echo is not None and is_echo(topic.name, data):
                continue  # this process's own message, recorded from the bus already
            if ours is not None and not ours(data):
                self._not_ours += 1  # another namespace's node on a shared topic
                continue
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
                channel = self._channel(topic.name, topic.type_name)
            recv = info["received_timestamp"]
            add(channel, log_time=recv, data=data, publish_time=source or recv,
                sequence=(info["publication_sequence_number"] or 0) & 0xFFFFFFFF)
            n += 1
            if live is not None:
                live.offer(topic.name, topic.type_name, data, recv)
            if kind:
                self._note(kind, data, cls)
        topic.count += n
        return taken

    def _kind(self, name: str) -> str:
        """``diagnostics``, ``clock`` or empty: what else the recorder reads from topic ``name``
        (decided once per topic or batch, not per message)."""
        return {topics.DIAGNOSTICS: "diagnostics", self._clock_topic: "clock"}.get(name, "")

    def _note(self, kind: str, data: bytes, cls: Any) -> None:
        if kind == "clock":
            self._latest_clock_ns = cdr.clock_ns(data)
        else:
            self._promised.note(data, cls)

    def owed(self) -> dict[str, int]:
        """Messages the nodes' final diagnostics say they published on a recorded topic, beyond
        what was recorded."""
        return self._promised.owed(self.counts(), recorded={*self._topics, *self._local})

    def drain(self) -> int:
        """Take everything waiting on every DDS subscription once round; return how many."""
        return sum(self._drain_one(t) for t in list(self._topics.values()))

    # --- status -----------------------------------------------------------------------------

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in (*self._topics.values(), *self._local.values()):
            if t.count:
                out[t.name] = out.get(t.name, 0) + t.count
        return out

    def _write_status(self, state: str) -> None:
        if not self._status_path:
            return
        elapsed = time.monotonic() - self._t_start
        total = sum(self.counts().values())
        status = {
            "state": state,
            "pid": os.getpid(),
            "wall_elapsed_s": elapsed,
            "clock_ns": self._latest_clock_ns,
            "messages": total,
            "counts": self.counts(),
            "subscribed": sorted({*self._topics, *self._local}),
            "skipped": self._skipped,
            "other_namespaces": self._not_ours,
            "final": self._promised.nodes(),
            "live_view": None if self._live is None else self._live.url,
        }
        tmp = f"{self._status_path}.tmp"
        with open(tmp, "w") as f:
            json.dump(status, f)
        os.replace(tmp, self._status_path)

    # --- work (driven by the container) -----------------------------------------------------

    def poll(self, now: float) -> float:
        """Take what DDS delivered (in batches, every ``poll_s`` while traffic flows: a wake-up
        costs more than taking a whole batch), look for new topics, write the status file."""
        if now >= self._next_graph:
            self.poll_graph()
            self._next_graph = now + self._graph_poll_s
        if now >= self._next_status:
            self._write_status(state="recording")
            self._next_status = now + STATUS_PERIOD_S
        if self._waiting and self.woken or now >= self._next_drain:
            self.woken = False
            if self.drain():
                self._idle_polls, self._waiting = 0, False
            else:
                self._idle_polls += 1
                # Idle for about 0.1 s: let the container block on the subscriptions instead,
                # and wake it (woken) when one has data.
                self._waiting = self._idle_polls > 100
            self._next_drain = now + (IDLE_DRAIN_S if self._waiting else self._poll_s)
        return min(self._next_drain, self._next_graph, self._next_status)

    def wait_handles(self) -> list[Any]:
        if not self._waiting:
            return []
        return [sub for t in self._topics.values() for sub in t.subscriptions()]

    def _drain_to_the_end(self) -> None:
        """After the stop: publishers that are shutting down may still be delivering, and nodes on
        other hosts send their final diagnostics once the launcher releases them (it reads the
        status file: ``final``)."""
        idle_since = time.monotonic()
        give_up = idle_since + self._owed_wait_s
        next_status = idle_since
        while True:
            if self.drain():
                idle_since = time.monotonic()
                continue
            now = time.monotonic()
            if now >= next_status:
                self._write_status(state="draining")
                next_status = now + 0.2
            if now - idle_since >= self._drain_idle_s:
                # Owed by a publisher that is still there (one that exited can send nothing more).
                owed = {t: n for t, n in self.owed().items() if self.count_publishers(t) > 0}
                unfinished = sorted(self._expect_final - set(self._promised.complete()))
                if not owed and not unfinished:
                    break
                if now > give_up:
                    lacking = [f"{t} {n}" for t, n in sorted(owed.items())]
                    lacking += [f"the final diagnostics of {n}" for n in unfinished]
                    print(f"fxts_recorder: stopped with messages still owed after {self._owed_wait_s:g} s: "
                          + ", ".join(lacking), file=sys.stderr)
                    break
            self.poll_graph()
            time.sleep(0.005)

    def finish(self) -> None:
        """Drain what is still coming, then finalise the file (summary section, statistics)."""
        if self._finished:
            return
        self._finished = True
        if self._writer is None:  # never wired: no bag was opened
            return
        self._drain_to_the_end()
        self._writer.finish()
        self._file.close()
        elapsed = time.monotonic() - self._t_start
        self._write_status(state="done")
        total = sum(self.counts().values())
        print(f"fxts_recorder: {total} messages on {len(self.counts())} topics in {elapsed:.1f} s -> {self._path}",
              file=sys.stderr)
        if self._live is not None:
            self._live.close()
            print(f"fxts_recorder: live view {self._live.url}: forwarded {self._live.forwarded} of {total} messages "
                  f"(at most {self._live_max_hz:g} per topic and second; {self._live.errors} refused)", file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_recorder``: the recorder alone in its process."""
    return process.run([Recorder], args)


if __name__ == "__main__":
    sys.exit(main())
