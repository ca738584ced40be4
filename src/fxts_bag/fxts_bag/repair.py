"""``launch.py repair``: rebuild a valid, indexed MCAP from a truncated or unfinalised one.

A recorder that is killed (SIGKILL, power loss) leaves ``run.mcap`` without its summary section,
and possibly cut in the middle of a record. Everything up to the last complete chunk is still
there: this reads the file sequentially with the mcap library's own :class:`StreamReader` (chunk
by chunk, so a damaged chunk is skipped, not fatal) and stops at the first incomplete record.

The recorder's writer (foxglove-sdk's, :mod:`fxts_bag.bag_writer`) streams the chunk it is filling
to the file as zstd emits it, under a placeholder header (lengths of all ones) that it fills in
when the chunk is complete. When reading stops at such a chunk, the complete records of its
compressed prefix are recovered too (:func:`_open_chunk_records`): a killed recorder loses only
what zstd had not compressed yet, and what the writer's file buffer held.

What was read is written with the mcap :class:`Writer`: same profile, schemas, channels (with
their metadata) and messages (log and publish times, sequence numbers, bytes unchanged), other
metadata records as they were, a fresh ``rosbag2`` metadata record counting what was recovered,
and a fresh summary with statistics and indexes.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import yaml

from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from fxts_bag.bag_writer import rosbag2_metadata

__all__ = ["RepairError", "RepairResult", "is_finalised", "repair"]


class RepairError(RuntimeError):
    """Nothing could be recovered (not an MCAP file, or cut inside its header)."""


@dataclass
class RepairResult:
    """What :func:`repair` found and wrote."""

    messages: int = 0
    channels: int = 0
    chunks: int = 0
    damaged_chunks: int = 0
    open_chunk_messages: int = 0
    """Messages recovered from the chunk the writer was filling when it stopped."""
    complete: bool = False
    """The input had its footer: nothing was lost."""
    stopped_at: str = ""
    """Why reading stopped early (the truncation), empty when the input was complete."""
    counts: dict[str, int] = field(default_factory=dict)


def is_finalised(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is an MCAP with a summary section (readable by seeking readers)."""
    from mcap.reader import make_reader  # noqa: PLC0415

    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - a cut file raises any of several mcap and struct errors
        # (McapError, EOFError, KeyError, and struct.error where the cut leaves the bytes of a
        # "footer" whose summary offset points at a record that runs past the end)
        return False
    return summary is not None and summary.statistics is not None


def repair(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> RepairResult:
    """Copy every complete record of ``src`` into a new, finalised MCAP at ``dst``."""
    src, dst = Path(src), Path(dst)
    result = RepairResult()
    schemas: dict[int, int] = {}  # input schema id -> output schema id
    schema_names: dict[int, str] = {}
    channels: dict[int, int] = {}
    channel_records: dict[int, Channel] = {}
    pending: dict[int, Channel] = {}  # channels whose schema has not been seen yet
    times: list[int] = []  # the first and last log time written
    writer: Writer | None = None
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        reader = StreamReader(fin, emit_chunks=True, record_size_limit=1 << 31)
        records = reader.records
        try:
            first = next(records)
        except Exception as exc:  # noqa: BLE001 - the mcap reader raises several types on bad input
            msg = f"{src} is not a readable MCAP file ({type(exc).__name__}: {exc})"
            raise RepairError(msg) from None
        if not isinstance(first, Header):
            msg = f"{src} does not start with an MCAP header"
            raise RepairError(msg)
        writer = Writer(fout, compression=CompressionType.ZSTD)
        writer.start(profile=first.profile, library=first.library or "fxts repair")

        def take(record: object) -> None:
            if isinstance(record, Schema):
                if record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                    schema_names[record.id] = record.name
            elif isinstance(record, Channel):
                if record.id not in channels:
                    if record.schema_id and record.schema_id not in schemas:
                        pending[record.id] = record
                        return
                    channels[record.id] = writer.register_channel(
                        topic=record.topic, message_encoding=record.message_encoding,
                        schema_id=schemas.get(record.schema_id, 0), metadata=dict(record.metadata))
                    channel_records[record.id] = record
                    result.channels += 1
            elif isinstance(record, Message):
                cid = channels.get(record.channel_id)
                if cid is None and record.channel_id in pending:
                    take(pending.pop(record.channel_id))
                    cid = channels.get(record.channel_id)
                if cid is None:
                    return  # a message without its channel cannot be decoded by anyone
                writer.add_message(cid, log_time=record.log_time, data=record.data,
                                   publish_time=record.publish_time, sequence=record.sequence)
                result.messages += 1
                result.counts[record.channel_id] = result.counts.get(record.channel_id, 0) + 1
                if not times:
                    times[:] = [record.log_time, record.log_time]
                elif record.log_time < times[0]:
                    times[0] = record.log_time
                elif record.log_time > times[1]:
                    times[1] = record.log_time
            elif isinstance(record, Metadata) and record.name != "rosbag2":  # rewritten below
                writer.add_metadata(record.name, dict(record.metadata))

        topic_of: dict[int, str] = {}
        end_of_last = fin.tell()  # where the record being read starts
        try:
            for record in records:
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception:  # noqa: BLE001 - a damaged chunk: skip it, keep the rest
                        result.damaged_chunks += 1
                        continue
                    result.chunks += 1
                    for r in inner:
                        if isinstance(r, Channel):
                            topic_of[r.id] = r.topic
                        take(r)
                elif isinstance(record, Footer):
                    result.complete = True
                else:
                    if isinstance(record, Channel):
                        topic_of[record.id] = record.topic
                    take(record)
                end_of_last = fin.tell()
        except Exception as exc:  # noqa: BLE001 - truncation shows as EndOfFile, struct or magic errors
            result.stopped_at = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            before = result.messages
            for r in _open_chunk_records(fin, end_of_last):
                if isinstance(r, Channel):
                    topic_of[r.id] = r.topic
                take(r)
            result.open_chunk_messages = result.messages - before
        topics = []
        for cid, ch in channel_records.items():
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles") or "[]") or []
            topics.append((ch.topic, schema_names.get(ch.schema_id, ""), qos, ch.metadata.get("topic_type_hash", ""),
                           result.counts.get(cid, 0)))
        start = times[0] if times else 0
        writer.add_metadata("rosbag2", rosbag2_metadata(
            topics, starting_ns=start, duration_ns=(times[1] - start) if times else 0, file_name=dst.name,
            custom={"repaired_from": src.name}))
        writer.finish()
    result.counts = {topic_of.get(cid, str(cid)): n for cid, n in result.counts.items()}
    return result


_OPEN_LENGTH = (1 << 64) - 1
"""The length a chunk's header carries while the writer is still filling it."""
_CHUNK_OPCODE = 0x06


def _open_chunk_records(fin: BinaryIO, offset: int) -> Iterator[object]:
    """The complete records of a chunk the writer was filling at ``offset`` (placeholder header,
    compressed data cut anywhere); nothing if no such chunk starts there."""
    fin.seek(offset)
    head = fin.read(1 + 8 + 8 + 8 + 8 + 4 + 4)
    if len(head) < 41:
        return
    opcode, length, _start, _end, _size, _crc, name_len = struct.unpack("<BQQQQII", head)
    if opcode != _CHUNK_OPCODE or length != _OPEN_LENGTH or name_len > 16:
        return
    compression = fin.read(name_len).decode(errors="replace")
    fin.read(8)  # the records' length: a placeholder too
    data = fin.read()
    if compression == "zstd":
        data = _zstd_prefix(data)
    elif compression != "":
        return  # lz4: not written by our recorder
    reader = StreamReader(io.BytesIO(data), skip_magic=True, record_size_limit=len(data) + 1)
    try:
        yield from reader.records
    except Exception:  # noqa: BLE001 - the last record is cut: the ones before it are complete
        return


def _zstd_prefix(data: bytes) -> bytes:
    """What a cut zstd stream decompresses to, up to where it stops making sense."""
    import zstandard  # noqa: PLC0415 - the mcap library's own zstd binding

    out = bytearray()
    decomp = zstandard.ZstdDecompressor().decompressobj()
    step = 1 << 16
    for i in range(0, len(data), step):
        try:
            out += decomp.decompress(data[i:i + step])
        except zstandard.ZstdError:
            break
    return bytes(out)


def main(bag: Path, *, out: Path | None = None) -> int:
    """``launch.py repair BAG [--out OUT]``: repair (in place unless ``out``; the damaged original
    is kept as ``BAG.damaged``). The launcher then writes a missing summary
    (:func:`fxts_bringup.run_outputs.summary_after_repair`).
    """
    import sys  # noqa: PLC0415

    if not bag.is_file():
        print(f"launch.py repair: {bag} does not exist", file=sys.stderr)
        return 2
    from fxts_ros.filekind import MCAP_MAGIC, describe  # noqa: PLC0415

    with open(bag, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            # The same mistake as `replay report.md`, and the same exit code: invalid input.
            print(f"launch.py repair: {bag} is not an MCAP file ({describe(bag)})", file=sys.stderr)
            return 2
    if out is None and is_finalised(bag):
        print(f"[repair] {bag} is already a finalised MCAP (summary section present); nothing to do")
        target = bag
    else:
        src = bag
        target = out if out is not None else bag
        if out is None:
            src = bag.with_name(bag.name + ".damaged")
            os.replace(bag, src)
        try:
            result = repair(src, target)
        except RepairError as exc:
            if out is None:
                os.replace(src, bag)
            print(f"launch.py repair: {str(exc).replace(str(src), str(bag))}", file=sys.stderr)
            return 2  # nothing to recover: not an MCAP past its magic (cut inside the header)
        lost = "nothing lost" if result.complete else f"stopped at the truncation ({result.stopped_at})"
        opened = (f", {result.open_chunk_messages} from the chunk being written" if result.open_chunk_messages
                  else "")
        print(f"[repair] {target}: {result.messages} messages on {result.channels} channels from "
              f"{result.chunks} complete chunks ({result.damaged_chunks} damaged){opened}; {lost}")
        for topic, n in sorted(result.counts.items()):
            print(f"[repair]   {topic}: {n}")
        if out is None:
            print(f"[repair] original kept as {src}")
    return 0
