"""``launch.py replay``: republish a recorded MCAP (raw CDR bytes, /clock included) with its timing.

Messages go out in log-time order. ``clock="log"`` (the default) paces them by their log time,
the wall-clock time the recorder received them: message ``k`` goes out ``(log_time_k - first) /
rate`` after the start, so a lockstep run (often slower than real time) replays at the speed it
was recorded. ``clock="sim"`` paces by the recorded ``/clock`` instead: each ``/clock`` message
goes out ``(clock - first clock) / rate`` after the start and the messages after it follow at
once, so ``rate 1`` is simulated time at real-time speed (the bag must hold ``/clock``; it is
read for pacing even when ``topics`` leaves it out). ``rate 0``: as fast as possible.

Each topic gets a publisher with the recorded reliability and durability
(``offered_qos_profiles``) and a KEEP_ALL history, so a reliable subscriber gets every message.
Before exiting, replay waits until every reliable subscriber has acknowledged everything.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

from fxts_bag.rosenv import Stop, use_domain
from fxts_ros.domain import live_runs_text

CLOCKS = ("log", "sim")
CLOCK_TOPIC = "/clock"


def unreadable(bag: Path) -> str | None:
    """Why ``bag`` cannot be replayed as it is (one line, saying what to do), or None.

    Not an MCAP at all is named with what the file looks like; an MCAP that a seeking reader
    cannot open (no summary section, or cut in the middle of a record: a recorder that was
    killed) is pointed at ``launch.py repair``, which makes it whole.
    """
    from fxts_ros.filekind import MCAP_MAGIC, describe  # noqa: PLC0415

    try:
        with open(bag, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                return f"{bag} is not an MCAP file ({describe(bag)})"
            f.seek(0)
            summary = make_reader(f).get_summary()
    except OSError as exc:
        return f"cannot read {bag}: {exc.strerror or exc}"
    except Exception:  # noqa: BLE001 - a cut file raises any of several mcap and struct errors
        summary = None
    if summary is None:
        return f"{bag} is truncated or was not finalised: run `launch.py repair {bag}`"
    return None


def main(bag: Path, *, rate: float, domain_id: int, topics: list[str] | None = None,
         wait_subscribers: int = 0, wait_timeout_s: float = 30.0, clock: str = "log") -> int:
    """Replay ``bag`` on ``domain_id``; returns the exit code (0, 1 failed, 2 bad arguments or a bag that is no
    MCAP or needs ``launch.py repair``, 130 stopped)."""
    if clock not in CLOCKS:
        print(f"launch.py replay: --clock must be one of {', '.join(CLOCKS)}, got {clock!r}", file=sys.stderr)
        return 2
    if not bag.is_file():
        print(f"launch.py replay: no such file {bag}", file=sys.stderr)
        return 2
    if not (math.isfinite(rate) and rate >= 0):
        print(f"launch.py replay: --rate must be a finite number >= 0 (0: no waiting), got {rate:g}", file=sys.stderr)
        return 2
    problem = unreadable(bag)
    if problem is not None:
        print(f"launch.py replay: {problem}", file=sys.stderr)
        return 2
    live = live_runs_text(domain_id)
    if live is not None:
        # Its messages would go into that run's bag, summary and report as if the run's own nodes
        # had published them.
        print(f"launch.py replay: ROS domain id {domain_id} is in use by a live fxts run ({live}): replaying "
              "into it would mix this bag's messages into that run's recording; give another --domain-id",
              file=sys.stderr)
        return 2
    use_domain(domain_id)
    import rclpy  # noqa: PLC0415 - after the domain is set
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from fxts_bag import bagqos  # noqa: PLC0415
    from fxts_bag.recorded_topics import import_type  # noqa: PLC0415

    stop = Stop()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fxts_replay", enable_rosout=False, start_parameter_services=False)
    try:
        with open(bag, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert summary is not None  # unreadable() said so
            absent = sorted(set(topics or ()) - {ch.topic for ch in summary.channels.values()})
            if absent:
                have = ", ".join(sorted({ch.topic for ch in summary.channels.values()}))
                print(f"launch.py replay: not in {bag}: {', '.join(absent)} (it has {have})", file=sys.stderr)
                return 2
            pubs = {}
            for cid, ch in summary.channels.items():
                if topics and ch.topic not in topics:
                    continue
                schema = summary.schemas[ch.schema_id]
                try:
                    cls = import_type(schema.name)
                except (ImportError, AttributeError, ValueError):
                    print(f"launch.py replay: skipping {ch.topic}: type {schema.name} not importable",
                          file=sys.stderr)
                    continue
                profile = bagqos.load_first(ch.metadata.get("offered_qos_profiles", "")) or QoSProfile(
                    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
                pubs[cid] = node.create_publisher(cls, ch.topic, profile)
            pace_cid = None
            if clock == "sim":
                pace_cid = next((cid for cid, ch in summary.channels.items() if ch.topic == CLOCK_TOPIC), None)
                if pace_cid is None:
                    print(f"launch.py replay: --clock sim needs {CLOCK_TOPIC} in {bag}, which has none",
                          file=sys.stderr)
                    return 2
            print(f"[replay] {bag}: {len(pubs)} topics on ROS domain {domain_id}, rate {rate:g}, "
                  f"paced by {'the recorded /clock' if pace_cid is not None else 'log time'}", flush=True)
            if wait_subscribers > 0:
                deadline = time.monotonic() + wait_timeout_s
                while any(p.get_subscription_count() < wait_subscribers for p in pubs.values()):
                    if stop.requested or time.monotonic() > deadline:
                        print(f"launch.py replay: not every topic had {wait_subscribers} subscriber(s) "
                              f"within {wait_timeout_s:g} s", file=sys.stderr)
                        return 1
                    time.sleep(0.02)
            from fxts_ros.cdr import clock_ns  # noqa: PLC0415 - imports the message types

            sent = 0
            first = bag_ns = None
            start = time.monotonic()
            next_report = start + 1.0
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                pub = pubs.get(channel.id)
                if pace_cid is None:
                    if pub is None:
                        continue
                    bag_ns = message.log_time
                elif channel.id == pace_cid:
                    bag_ns = clock_ns(message.data)
                if bag_ns is not None and first is None:
                    first = bag_ns
                if rate > 0 and bag_ns is not None:
                    due = start + (bag_ns - first) / 1e9 / rate
                    # In slices: a signal does not cut a sleep short (PEP 475), and a slow --rate
                    # makes a gap of the recording minutes long (a Ctrl-C waited for it).
                    while not stop.requested and (delay := due - time.monotonic()) > 0.0005:
                        time.sleep(min(delay, 0.05))
                if pub is not None:
                    pub.publish(message.data)
                    sent += 1
                if stop.requested:
                    break
                now = time.monotonic()
                if now >= next_report and bag_ns is not None:
                    print(f"[replay] {sent} messages, {(bag_ns - first) / 1e9:.2f} s of the bag "
                          f"({'simulated' if pace_cid is not None else 'log'} time)", flush=True)
                    next_report = now + 1.0
        from rclpy.duration import Duration  # noqa: PLC0415

        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=10))
        outcome = "interrupted" if stop.requested else "done"
        print(f"[replay] {outcome}: {sent} messages in {time.monotonic() - start:.2f} s", flush=True)
        return 130 if stop.requested else 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
