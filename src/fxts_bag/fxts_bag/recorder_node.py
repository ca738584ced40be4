"""The recorder: every topic of the graph, as raw CDR, into one MCAP file in rosbag2's convention.

A component (:class:`fxts_ros.component.Component`) composed of pieces with one job each:

* the in-process tap (here): in a container with other nodes every message a node of the process
  publishes reaches the recorder already serialised, with its publish time, through the bus
  (:class:`fxts_ros.intra.Tap`), and nothing of it goes through DDS;
* :mod:`fxts_bag.subscriptions`: discovery and the DDS subscriptions for everything else, with
  their re-subscription and de-duplication;
* :mod:`fxts_bag.bag_writer`: the MCAP file (foxglove-sdk's Rust writer);
* :mod:`fxts_bag.run_status`: the status the launcher follows (``fxts/recorder_status``);
* :mod:`fxts_bag.final_counts`: what the nodes' final /diagnostics promise;
* :mod:`fxts_bag.foxglove_bridge`: the live view (``foxglove_port`` >= 0), offered every message
  after it is written.

The container polls it (:meth:`Recorder.poll`): it drains the DDS subscriptions every ``poll_s``
while traffic flows (a wake-up costs more than taking a whole batch, and on two cores the
recorder must not starve the lockstep loop), blocks on them once idle for about 0.1 s, looks for
new topics every ``graph_poll_s`` and publishes its status.

On SIGINT/SIGTERM it keeps taking until every subscription has been idle for ``drain_idle_s``,
then finalises the file (summary with statistics) and publishes DONE. Idle is not enough while a
node's final ``/diagnostics`` (``published:<topic>`` counts) promise more than was recorded and
that topic still has a publisher: a reliable writer resends what a lagging reader missed only at
its next heartbeat, which can leave the reader idle for longer than ``drain_idle_s`` (all
processes get SIGTERM together when the launcher dies). Then it waits up to ``owed_wait_s``, as
long as the nodes wait for acknowledgements, and says what stayed missing.

Parameters: ``out`` (MCAP path, required), ``graph_poll_s`` (0.25), ``drain_idle_s`` (0.5),
``owed_wait_s`` (10), ``chunk_size`` (bytes, 4 MiB), ``compression_threads`` (0), ``poll_s``
(0.001), ``depth`` (0: KEEP_ALL), ``expect_final``, ``foxglove_port`` (-1: off),
``foxglove_max_hz`` (100).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from fxts_bag import foxglove_bridge, run_status
from fxts_bag.bag_writer import BagTopic, BagWriter
from fxts_bag.final_counts import FinalCounts
from fxts_bag.recorded_topics import import_type, known_topics, latched_topics
from fxts_bag.subscriptions import Subscriptions
from fxts_ros import cdr, diagnostics, process, topics
from fxts_ros.component import Component
from fxts_ros.host import Host
from fxts_ros.intra import Outlet, Tap
from fxts_ros.params import Param, declare

IDLE_DRAIN_S = 0.1
"""While idle (blocked on its subscriptions) the recorder still looks this often."""

PARAMS = (
    Param("out", "", "Path of the MCAP file to write (required)."),
    Param("graph_poll_s", 0.25, "How often the graph is searched for new topics [s].", min_value=0.01, max_value=60.0),
    Param("drain_idle_s", 0.5, "After the stop: quiet time that ends the recording [s].", min_value=0.0, max_value=60.0),
    Param("owed_wait_s", diagnostics.ACK_TIMEOUT_S,
          "After the stop: how long to wait for messages the nodes' final diagnostics promise [s].",
          min_value=0.0, max_value=600.0),
    Param("chunk_size", 4 << 20, "MCAP chunk size [bytes, uncompressed]; a killed recorder loses only what zstd "
          "had not compressed yet (see fxts_bag.repair).", min_value=1024, max_value=1 << 30),
    Param("compression_threads", 0, "zstd worker threads; 0: zstd compresses in the writing call, 128 KiB at a "
          "time (with workers the loop still waits for them, and a killed recorder loses the whole open chunk).",
          min_value=0, max_value=16),
    Param("poll_s", 0.001, "While traffic flows, how often DDS subscriptions are drained [s].",
          min_value=0.0, max_value=1.0),
    Param("depth", 0, "History of the DDS subscriptions; 0: KEEP_ALL.", min_value=0, max_value=1_000_000),
    Param("expect_final", None, "Nodes (full names) whose final diagnostics the end of the recording waits for "
          "(up to owed_wait_s): nodes on other hosts, released by the launcher at the end.",
          type="string_array"),
    Param("foxglove_port", -1, "Serve the recorded topics live on ws://127.0.0.1:PORT (0: a free port; -1: off).",
          min_value=-1, max_value=65535),
    Param("record_guests", False, "Also record topics that only nodes of other namespaces publish (a guest's "
          "launch.py node under a namespace of its own); the graph's topics are always recorded."),
    Param("foxglove_max_hz", foxglove_bridge.DEFAULT_MAX_HZ,
          "Live view: messages forwarded per topic and second at most (0: all); the bag keeps every one [Hz].",
          min_value=0.0, max_value=1e6),
)


class Recorder(Component):
    """Taps the bus, subscribes raw to everything else, and writes it all to one MCAP file."""

    serves_executor = False  # no timers, no parameter services: nothing for the executor

    def __init__(self, *, host: Host) -> None:
        super().__init__("fxts_recorder", host=host, start_parameter_services=False)
        values = declare(self, PARAMS)
        if not values["out"]:
            msg = "fxts_recorder.out (path of the MCAP file to write) is required"
            raise ValueError(msg)
        self._path = values["out"]
        self._graph_poll_s = float(values["graph_poll_s"])
        self._drain_idle_s = float(values["drain_idle_s"])
        self._owed_wait_s = float(values["owed_wait_s"])
        self._chunk_size = int(values["chunk_size"])
        self._compression_threads = int(values["compression_threads"])
        self._poll_s = float(values["poll_s"])
        self._expect_final = set(values["expect_final"] or ())
        self._live_port = int(values["foxglove_port"])
        self._live_max_hz = float(values["foxglove_max_hz"])
        self._live: foxglove_bridge.FoxgloveBridge | None = None
        self._namespace = self.get_namespace()
        """The run's namespace: its topics, and on the shared ones its nodes' messages only."""
        self._promised = FinalCounts()
        self._clock_data = b""
        self._bus = host.bus
        self._status = run_status.RunStatus(self, bag=str(self._path))
        self._dds = Subscriptions(self, bus=self._bus, host=host, namespace=self._namespace,
                                  depth=int(values["depth"]), lane=self._lane, exclude=[self._status.topic],
                                  guests=bool(values["record_guests"]))
        # The bag is opened once the container is wired: a configuration error of a node created
        # later leaves no empty bag behind.
        self._bag: BagWriter | None = None
        self._by_outlet: dict[Outlet, BagTopic] = {}
        self._t_start = time.monotonic()
        self._finished = False
        self._bus.taps.append(Tap(self._on_local, self.full_name, writer=self._writer_for))
        now = time.monotonic()
        self._next_drain = self._next_graph = now
        self._idle_polls = 0
        self._waiting = False

    def on_wired(self) -> None:
        """Open the bag, subscribe the known topics that no node in this process publishes (the
        bus has the others), then say READY: the launcher starts the other processes only then.

        The live view starts first: a port taken meanwhile is a configuration error (exit 2)
        that leaves no bag behind."""
        if self._live_port >= 0:
            self._live = foxglove_bridge.FoxgloveBridge(port=self._live_port, max_hz=self._live_max_hz,
                                                        latched=latched_topics(self._namespace))
            for name, (type_name, _durability) in known_topics(self._namespace).items():
                self._live.advertise(name, type_name)  # a viewer can subscribe before the first message
            self.get_logger().info(f"live view on {self._live.url} (Foxglove WebSocket)")
        Path(self._path).parent.mkdir(parents=True, exist_ok=True)
        self._bag = BagWriter(self._path, chunk_size=self._chunk_size,
                              compression_threads=self._compression_threads)
        self._dds.subscribe_known()
        self._publish_status(run_status.READY)

    # --- writing ------------------------------------------------------------------------------

    def _on_local(self, item: tuple[Outlet, bytes, int]) -> None:
        """A message published in this process (serialised once for every reader)."""
        outlet, data, t_ns = item
        lane = self._by_outlet.get(outlet)
        if lane is None:
            lane = self._by_outlet[outlet] = self._lane(outlet.topic, outlet.type_name, t_ns)
        lane.log(data, t_ns)
        lane.count += 1
        if lane.after is not None:
            lane.after(lane, data, t_ns)

    def _writer_for(self, outlet: Outlet) -> Any:
        """How this process's ``outlet`` writes into the bag: the channel's own writing call where
        nothing else is done with its messages (counted from the outlet's count), else :meth:`_on_local`'s work."""
        lane = self._by_outlet.get(outlet)
        if lane is None:
            lane = self._by_outlet[outlet] = self._lane(outlet.topic, outlet.type_name, time.time_ns())
        if lane.after is None:
            lane.local.append((outlet, outlet.count - 1))  # the message being published is the first
            return lane.log

        def write(data: bytes, t_ns: int) -> None:
            lane.log(data, t_ns)
            lane.count += 1
            lane.after(lane, data, t_ns)  # type: ignore[misc]

        return write

    def _lane(self, name: str, type_name: str, first_ns: int) -> BagTopic:
        """The bag's topic ``name`` (its channel is created at the first message, whoever
        delivers it), with what else the recorder does with each of its messages."""
        bag = self._bag
        assert bag is not None, "messages before the recorder was wired"
        lane = bag.topics.get(name)
        if lane is not None:
            return lane
        profiles = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
        if not profiles:  # in-process publishers the graph cache does not list yet
            profiles = [o.qos for o in self._bus.outlets(name)]
        lane = bag.topic(name, type_name, profiles, first_ns=first_ns)
        todo = []
        if name == topics.CLOCK:
            todo.append(self._note_clock)
        elif name == topics.DIAGNOSTICS:
            cls = import_type(type_name)
            promised = self._promised
            todo.append(lambda _lane, data, _t: promised.note(data, cls))
        if self._live is not None:
            live = self._live
            todo.append(lambda lane, data, t: live.offer(lane.name, lane.type_name, data, t))
        if len(todo) == 1:
            lane.after = todo[0]
        elif todo:
            def after(lane: BagTopic, data: bytes, t: int) -> None:
                for f in todo:
                    f(lane, data, t)
            lane.after = after
        return lane

    def _note_clock(self, _lane: BagTopic, data: bytes, _t: int) -> None:
        self._clock_data = data  # decoded when the status is published, not 10,000 times a second

    # --- what was recorded --------------------------------------------------------------------

    def counts(self) -> dict[str, int]:
        """``{topic: messages written}``."""
        bag = self._bag
        return {} if bag is None else {n: w for n, t in bag.topics.items() if (w := t.written())}

    def owed(self) -> dict[str, int]:
        """Messages the nodes' final diagnostics say they published on a recorded topic, beyond
        what was recorded."""
        recorded = {*self._dds.topics, *(self._bag.topics if self._bag is not None else ())}
        return self._promised.owed(self.counts(), recorded=recorded)

    def _publish_status(self, state: int) -> None:
        clock = cdr.clock_ns(self._clock_data) if self._clock_data else None
        self._status.publish(state, clock_ns=clock, counts=self.counts(), final=self._promised.nodes(),
                             complete=self._promised.complete(), other_namespaces=self._dds.not_ours,
                             live_view=None if self._live is None else self._live.url)

    # --- work (driven by the container) -------------------------------------------------------

    def poll(self, now: float) -> float:
        """Take what DDS delivered (in batches, every ``poll_s`` while traffic flows), look for
        new topics, publish the status."""
        dds = self._dds
        if now >= self._next_graph:
            dds.poll_graph()
            self._next_graph = now + self._graph_poll_s
        if self._status.due(now):
            self._publish_status(run_status.RECORDING)
        if self._waiting and self.woken or now >= self._next_drain:
            self.woken = False
            if dds.drain():
                self._idle_polls, self._waiting = 0, False
            else:
                self._idle_polls += 1
                # Idle for about 0.1 s: let the container block on the subscriptions instead,
                # and wake it (woken) when one has data.
                self._waiting = self._idle_polls > 100
            self._next_drain = now + (IDLE_DRAIN_S if self._waiting else self._poll_s)
        return min(self._next_drain, self._next_graph, self._status.next_at)

    def wait_handles(self) -> list[Any]:
        return self._dds.wait_handles() if self._waiting else []

    def _drain_to_the_end(self) -> None:
        """After the stop: publishers that are shutting down may still be delivering, and nodes on
        other hosts send their final diagnostics once the launcher releases them (it follows the
        status: ``final_nodes``)."""
        dds = self._dds
        idle_since = time.monotonic()
        give_up = idle_since + self._owed_wait_s
        while True:
            if dds.drain():
                idle_since = time.monotonic()
                continue
            now = time.monotonic()
            if self._status.due(now) or self._status.state != run_status.DRAINING:
                self._publish_status(run_status.DRAINING)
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
            dds.poll_graph()
            time.sleep(0.005)

    def finish(self) -> None:
        """Drain what is still coming, finalise the file (summary section, statistics), say DONE."""
        if self._finished:
            return
        self._finished = True
        if self._bag is None:  # never wired: no bag was opened
            return
        self._drain_to_the_end()
        self._bag.close()
        elapsed = time.monotonic() - self._t_start
        self._publish_status(run_status.DONE)
        counts = self.counts()
        total = sum(counts.values())
        print(f"fxts_recorder: {total} messages on {len(counts)} topics in {elapsed:.1f} s -> {self._path}",
              file=sys.stderr)
        if not self._status.delivered():
            print("fxts_recorder: a subscriber of the status did not acknowledge DONE", file=sys.stderr)
        if self._live is not None:
            self._live.close()
            print(f"fxts_recorder: live view {self._live.url}: forwarded {self._live.forwarded} of {total} messages "
                  f"(at most {self._live_max_hz:g} per topic and second; {self._live.errors} refused)", file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    """Entry point ``fxts_recorder``: the recorder alone in its process."""
    return process.run([Recorder], args)


if __name__ == "__main__":
    sys.exit(main())
