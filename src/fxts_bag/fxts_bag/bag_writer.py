"""The bag writer: raw CDR messages into one MCAP file in rosbag2's convention.

The file is written by foxglove-sdk's MCAP writer (Rust, ``foxglove.open_mcap``): a message costs
one call into it (``BagTopic.log(data, log_time_ns)``), a fifth of what the pure-Python ``mcap``
writer cost (docs/performance.md). zstd compresses the open chunk as it fills, 128 KiB at a time,
in the call that completes such a block. ``compression_threads`` > 0 hands that work to zstd's
own threads, but it does not free the loop: the SDK's ``log`` keeps the interpreter while it waits
for them, at the end of every chunk, and zstd then holds the whole open chunk uncompressed in
memory, where a killed recorder loses it (measured, docs/performance.md; the recorder uses 0).

What the file holds, as rosbag2 (Jazzy) writes it with its MCAP storage plugin:

* profile ``ros2``; one schema per type, named ``pkg/msg/Type``, encoding ``ros2msg``, with the
  full definition (:mod:`fxts_bag.msgdefs`); message encoding ``cdr``;
* channel metadata ``offered_qos_profiles`` (the publishers' QoS, :mod:`fxts_bag.bagqos`) and
  ``topic_type_hash`` (the type's RIHS01 hash, as rosidl generated it);
* zstd chunks, message indexes and a summary section with statistics (PlotJuggler needs them);
* at the end, the ``rosbag2`` metadata record (``serialized_metadata``: the bag's
  ``metadata.yaml``, version 9), as rosbag2 writes it when it closes a file.

Two conventions differ from the pure-Python writer, because the SDK chooses them for every
message: publish time is the log time, and the sequence number is the channel's own count from
1 (rosbag2 writes 0). For messages published in the recorder's process (every graph message in
the default composition) publish time was the log time already; for messages taken from DDS the
writer's source timestamp is not kept (the log time is when the recorder took them).

A writer killed mid-run leaves the chunks it completed, and the one it was writing compressed up
to the last block zstd emitted, under a placeholder header: :mod:`fxts_bag.repair` rebuilds the
file from both.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fxts_bag import bagqos, msgdefs

__all__ = ["LIBRARY", "BagTopic", "BagWriter", "rosbag2_metadata"]

LIBRARY = "fxts_recorder 0.2 (foxglove-sdk mcap writer)"
"""Who wrote the bag, in the rosbag2 record's ``custom_data`` (the MCAP header names the SDK)."""
ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
"""rosbag2's metadata version in Jazzy (QoS policies by name)."""


@dataclass(eq=False)
class BagTopic:
    """One topic of the bag: its channel's ``log(data, log_time_ns)`` and what was written."""

    name: str
    type_name: str
    log: Callable[[bytes, int], None]
    qos: list[dict[str, Any]]
    """The offered QoS profiles written into the channel's metadata (rosbag2's v9 dicts)."""
    type_hash: str = ""
    count: int = 0
    """Messages written (the writers of the recorder count them as they log)."""
    after: Callable[[BagTopic, bytes, int], None] | None = None
    """Called with every message after it was written (the live view, the final diagnostics)."""
    first_ns: int = 0
    """Log time of the first message (the rosbag2 record's start)."""
    local: list[tuple[Any, int]] = field(default_factory=list)
    """In-process publishers (``fxts_ros.intra.Outlet``) whose messages are written straight by
    :attr:`log`, uncounted: ``(outlet, its count before the first)``; :meth:`written` adds them."""

    def written(self) -> int:
        """Messages written: those counted, and those of the in-process publishers since they began."""
        return self.count + sum(o.count - base for o, base in self.local)


class BagWriter:
    """An MCAP file being written; :meth:`topic` gives each topic its channel, :meth:`close`
    finalises it (summary, statistics, the rosbag2 record)."""

    def __init__(self, path: str | os.PathLike[str], *, chunk_size: int, compression_threads: int = 0) -> None:
        import foxglove  # noqa: PLC0415 - the SDK's import takes a while; only the recorder needs it
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions  # noqa: PLC0415

        self._foxglove = foxglove
        self.path = Path(path)
        # A context of its own: the channels of this file only (the live view has another).
        self._context = foxglove.Context()
        options = MCAPWriteOptions(profile="ros2", compression=MCAPCompression.Zstd, chunk_size=chunk_size,
                                   compression_threads=compression_threads)
        self._writer = foxglove.open_mcap(self.path, allow_overwrite=True, context=self._context,
                                          writer_options=options)
        self._schemas: dict[str, Any] = {}
        self.topics: dict[str, BagTopic] = {}
        self.started_ns = time.time_ns()
        self._closed = False

    def topic(self, name: str, type_name: str, qos_profiles: Iterable[Any], *, first_ns: int = 0) -> BagTopic:
        """The channel of ``name`` (created at its first message: the QoS its publishers offer
        then is what the metadata says)."""
        known = self.topics.get(name)
        if known is not None:
            return known
        fg = self._foxglove
        schema = self._schemas.get(type_name)
        if schema is None:
            schema = self._schemas[type_name] = fg.Schema(
                name=type_name, encoding="ros2msg", data=msgdefs.schema_text(type_name).encode())
        profiles = [bagqos.profile_dict(q) for q in qos_profiles]
        type_hash = msgdefs.type_hash(type_name)
        metadata = {"offered_qos_profiles": yaml.safe_dump(profiles, sort_keys=False).strip() if profiles else "",
                    "topic_type_hash": type_hash}
        channel = fg.Channel(name, schema=schema, message_encoding="cdr", metadata=metadata, context=self._context)
        # The SDK's own log, without Channel.log's type dispatch (bytes and a log time only).
        topic = self.topics[name] = BagTopic(name, type_name, channel.base.log, profiles, type_hash,
                                             first_ns=first_ns)
        return topic

    def close(self) -> None:
        """Write the rosbag2 record and finalise the file (its last chunk, the summary); once."""
        if self._closed:
            return
        self._closed = True
        topics = [t for t in self.topics.values() if t.written()]
        start = min((t.first_ns for t in topics if t.first_ns), default=self.started_ns)
        record = rosbag2_metadata(
            [(t.name, t.type_name, t.qos, t.type_hash, t.written()) for t in topics],
            starting_ns=start, duration_ns=max(0, time.time_ns() - start), file_name=self.path.name)
        self._writer.write_metadata("rosbag2", record)
        self._writer.close()


def rosbag2_metadata(topics: Iterable[tuple[str, str, list[dict[str, Any]], str, int]], *, starting_ns: int,
                     duration_ns: int, file_name: str, custom: Mapping[str, str] | None = None) -> dict[str, str]:
    """The ``rosbag2`` metadata record rosbag2 writes into an MCAP file it closes:
    ``{"serialized_metadata": <metadata.yaml, version 9>}``.

    ``topics``: ``(name, type, offered QoS dicts, type hash, message count)``. rosbag2's reader
    takes the counts and times from the summary's statistics and the rest from here (the version
    above all, which says how the channels' QoS strings read), so every key its decoder asks for
    is written.
    """
    topics = list(topics)
    total = sum(t[4] for t in topics)
    data = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(starting_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": qos, "type_description_hash": type_hash},
             "message_count": count}
            for name, type_name, qos, type_hash, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": int(starting_ns)},
                   "duration": {"nanoseconds": int(duration_ns)}, "message_count": total}],
        "custom_data": dict(custom) if custom is not None else {"recorder": LIBRARY},
        "ros_distro": ROS_DISTRO,
    }
    return {"serialized_metadata": yaml.safe_dump(data, sort_keys=False)}
