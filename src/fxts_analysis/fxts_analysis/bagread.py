"""A fast, ROS-free reader of what the summary and the plots need from a run's MCAP.

It reads only what is needed: the summary section (channels, schemas, statistics, the chunk
index), then, chunk by chunk, the message index of the wanted channels, and decodes the
fixed-layout messages of the 10 kHz topics (``SegwayState``, ``VoltageCommand``,
``ControllerStatus``: a header and fixed-size primitives) with numpy in bulk, every message of a
channel at once. Their layout is derived from the bag's own schema text (:func:`fixed_layout`),
not written down here: plain CDR (XCDR1, little endian, each primitive aligned to its size from
the start of the body, a string as its ``uint32`` length with the NUL and the bytes), what
:mod:`fxts_ros.cdr` writes and rclpy reads. The few variable-length messages (plans,
diagnostics) go through :mod:`fxts_analysis.cdr_plain` or, for a schema it does not know,
``mcap_ros2`` one by one. A chunk without a message index is scanned record by record.

Which messages are the run's, as :mod:`fxts_analysis.summary` has always judged it: a state,
command or plan with another ``header.frame_id`` than the plant's is outside input (counted,
left out); repeated, out-of-order and non-finite states are the accumulator's to reject
(:mod:`fxts_analysis.period_stats`). Every value carries its position in the recording (chunk,
offset), so that the accumulator can be fed as the recorder received them.
"""

from __future__ import annotations

import mmap
import os
import re
import struct
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

__all__ = ["BagIndex", "Batch", "PLANT_FRAMES", "fixed_layout", "iter_batches", "open_index"]

NS_PER_S = 1_000_000_000
DECOMPRESS_THREADS = max(1, min(2, os.cpu_count() or 1))
"""Threads that decompress chunks ahead of the decoding."""
PLANT_FRAMES = ("base_link", "")
"""segway_sim's ``header.frame_id`` (the controller and planner copy it); empty for recordings by
other tools."""

_PRIMITIVES = {"uint64": "<u8", "int64": "<i8", "float64": "<f8", "uint32": "<u4", "int32": "<i4", "uint8": "u1",
               "bool": "u1", "int8": "i1", "float32": "<f4", "uint16": "<u2", "int16": "<i2"}
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel id, sequence, log time, publish time
_OP_CHUNK, _OP_MESSAGE, _OP_MESSAGE_INDEX = 0x06, 0x05, 0x07


def constants(schema: str, prefix: str) -> dict[int, str]:
    """``{value: name}`` of the ``PREFIX_*`` constants of a ``.msg`` text (first part only)."""
    first = schema.split("=" * 80, 1)[0]
    out: dict[int, str] = {}
    for m in re.finditer(rf"^\s*\w+\s+{prefix}_(\w+)\s*=\s*(\d+)", first, flags=re.MULTILINE):
        out[int(m.group(2))] = m.group(1).lower()
    return out


_HEADER_FIELDS = [("builtin_interfaces/Time", "stamp"), ("string", "frame_id")]
_TIME_FIELDS = [("int32", "sec"), ("uint32", "nanosec")]


def fixed_layout(type_name: str, schema: str) -> tuple[tuple[str, str], ...] | None:
    """The fields after ``std_msgs/Header header`` when the bag's own schema of ``type_name`` is a
    header followed by fixed-size primitives only (``SegwayState``, ``VoltageCommand``,
    ``ControllerStatus``): such a message has one CDR layout per ``frame_id`` length, read from
    the schema itself; None for anything else (decoded one by one)."""
    from fxts_analysis.cdr_plain import sections  # noqa: PLC0415

    parts = sections(schema)
    own = parts.get("", [])
    if (not own or own[0] not in (("std_msgs/Header", "header"), ("Header", "header"))
            or parts.get("std_msgs/Header") != _HEADER_FIELDS or parts.get("builtin_interfaces/Time") != _TIME_FIELDS):
        return None
    rest = tuple(own[1:])
    if not rest or any(t not in _PRIMITIVES for t, _n in rest):
        return None
    return rest


def _dtype(layout: Sequence[tuple[str, str]], frame_len: int) -> tuple[np.dtype, int]:
    """The record dtype (offsets into the CDR bytes, encapsulation included) of a message whose
    ``header.frame_id`` takes ``frame_len`` bytes with its NUL; and the bytes it needs."""
    names = ["sec", "nanosec", "frame_len"]
    formats = ["<i4", "<u4", "<u4"]
    offsets = [4, 8, 12]
    pos = 12 + frame_len  # body offset after the string
    for type_name, name in layout:
        fmt = _PRIMITIVES[type_name]
        size = np.dtype(fmt).itemsize
        pos = (pos + size - 1) // size * size
        names.append(name)
        formats.append(fmt)
        offsets.append(4 + pos)
        pos += size
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 4 + pos}), 4 + pos


@dataclass
class ChannelInfo:
    id: int
    topic: str
    type_name: str
    schema: str
    layout: tuple[tuple[str, str], ...] | None


@dataclass
class BagIndex:
    """The summary section of a run's MCAP: what is in it and where."""

    path: Path
    channels: dict[int, ChannelInfo]
    chunks: list[Any]
    """The chunk indexes, in file order."""
    recorded: dict[str, int]
    """Messages per topic (the statistics)."""
    log_span_s: float
    message_count: int

    def ids(self, topics: Sequence[str]) -> dict[str, list[int]]:
        """The channel ids of each of ``topics`` (a topic may have several channels)."""
        out: dict[str, list[int]] = {t: [] for t in topics}
        for cid, ch in self.channels.items():
            if ch.topic in out:
                out[ch.topic].append(cid)
        return out


@dataclass
class _ChunkIndex:
    """An MCAP ChunkIndex record (the fields of ``mcap.records.ChunkIndex``)."""

    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int


_MAGIC = b"\x89MCAP0\r\n"


def _summary_section(path: Path) -> tuple[dict[int, Any], dict[int, Any], Any, list[_ChunkIndex]] | None:
    """``(schemas, channels, statistics, chunk indexes)`` of the summary section, parsed here (mcap's
    reader builds an object per record in Python: a tenth of a second per thousand chunks). None:
    anything unexpected (the caller asks mcap's reader)."""
    from types import SimpleNamespace  # noqa: PLC0415

    with open(path, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        if size < 8 + 9 + 20 + 8:
            return None
        f.seek(size - 8 - 29)
        tail = f.read(8 + 29)
        if tail[-8:] != _MAGIC or tail[0] != 0x02:
            return None
        summary_start, _offsets_start, _crc = struct.unpack_from("<QQI", tail, 9)
        if not summary_start:
            return None
        f.seek(summary_start)
        data = f.read(size - 8 - 29 - summary_start)
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    stats = None
    chunks: list[_ChunkIndex] = []
    pos, end = 0, len(data)
    u16, u32, u64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")

    def string(at: int) -> tuple[str, int]:
        (n,) = u32.unpack_from(data, at)
        return data[at + 4:at + 4 + n].decode(), at + 4 + n

    while pos + 9 <= end:
        op = data[pos]
        (length,) = u64.unpack_from(data, pos + 1)
        body, nxt = pos + 9, pos + 9 + length
        if op == 0x03:  # Schema
            (sid,) = u16.unpack_from(data, body)
            name, at = string(body + 2)
            encoding, at = string(at)
            (n,) = u32.unpack_from(data, at)
            schemas[sid] = SimpleNamespace(id=sid, name=name, encoding=encoding, data=data[at + 4:at + 4 + n])
        elif op == 0x04:  # Channel
            cid, sid = struct.unpack_from("<HH", data, body)
            topic, at = string(body + 4)
            encoding, at = string(at)
            channels[cid] = SimpleNamespace(id=cid, schema_id=sid, topic=topic, message_encoding=encoding)
        elif op == 0x0B:  # Statistics
            count, _sc, _cc, _ac, _mc, _chc, t0, t1 = struct.unpack_from("<QHIIIIQQ", data, body)
            (n,) = u32.unpack_from(data, body + 42)
            counts = dict(struct.iter_unpack("<HQ", data[body + 46:body + 46 + n]))
            stats = SimpleNamespace(message_count=count, message_start_time=t0, message_end_time=t1,
                                    channel_message_counts=counts)
        elif op == 0x08:  # ChunkIndex
            t0, t1, start, clen = struct.unpack_from("<QQQQ", data, body)
            (n,) = u32.unpack_from(data, body + 32)
            at = body + 36
            offs = dict(struct.iter_unpack("<HQ", data[at:at + n]))
            at += n
            (mil,) = u64.unpack_from(data, at)
            comp, at = string(at + 8)
            csize, usize = struct.unpack_from("<QQ", data, at)
            chunks.append(_ChunkIndex(t0, t1, start, clen, offs, mil, comp, csize, usize))
        pos = nxt
    if stats is None:
        return None
    return schemas, channels, stats, chunks


def open_index(path: str | Path) -> BagIndex:
    """Read the summary section of ``path`` (raises ValueError when it has none or no chunk index)."""
    path = Path(path)
    try:
        parsed = _summary_section(path)
    except (struct.error, UnicodeDecodeError, IndexError, OSError):
        parsed = None
    if parsed is not None:
        schemas, raw_channels, stats, chunk_list = parsed
    else:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None:
            msg = f"{path} has no summary section with statistics (was the recording finalised?)"
            raise ValueError(msg)
        schemas, raw_channels, stats, chunk_list = (summary.schemas, summary.channels, summary.statistics,
                                                    list(summary.chunk_indexes))
    channels = {}
    for cid, ch in raw_channels.items():
        schema = schemas.get(ch.schema_id)
        text = bytes(schema.data).decode(errors="replace") if schema is not None else ""
        name = schema.name if schema is not None else ""
        layout = fixed_layout(name, text) if ch.message_encoding == "cdr" else None
        channels[cid] = ChannelInfo(cid, ch.topic, name, text, layout)
    counts: dict[str, int] = {}
    for cid, n in stats.channel_message_counts.items():
        topic = raw_channels[cid].topic
        counts[topic] = counts.get(topic, 0) + n
    span = (stats.message_end_time - stats.message_start_time) / NS_PER_S if stats.message_count else 0.0
    chunks = sorted(chunk_list, key=lambda c: c.chunk_start_offset)
    if stats.message_count and not chunks:
        msg = f"{path} has no chunk index"
        raise ValueError(msg)
    return BagIndex(path, channels, chunks, counts, span, stats.message_count)


@dataclass
class Batch:
    """The wanted messages of a run of consecutive chunks, in recorded order per channel.

    ``fixed[topic]`` is a dict of arrays (every layout field, ``t_ns`` the header stamp,
    ``plant`` whether the frame is the plant's, ``key`` the position in the recording);
    ``decoded[topic]`` a list of ``(key, message)`` for the variable-length ones.
    """

    fixed: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    decoded: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    raw: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    """``(key, CDR bytes)`` of the ``raw_topics`` (their caller decodes what it needs)."""
    chunks: int = 0


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard  # noqa: PLC0415

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # noqa: PLC0415

        return lz4.frame.decompress(data)
    msg = f"unknown chunk compression {compression!r}"
    raise ValueError(msg)


def _chunk_payload(block: bytes) -> tuple[str, memoryview, int]:
    """``(compression, compressed records, uncompressed size)`` of the chunk record at the start of ``block``."""
    if block[0] != _OP_CHUNK:
        msg = "chunk index does not point at a chunk record"
        raise ValueError(msg)
    body = 9
    _start, _end, usize, _crc, clen = struct.unpack_from("<QQQII", block, body)
    comp = bytes(block[body + 32: body + 32 + clen]).decode()
    pos = body + 32 + clen
    (rlen,) = struct.unpack_from("<Q", block, pos)
    return comp, memoryview(block)[pos + 8: pos + 8 + rlen], usize


def _decompress_into(compression: str, data: memoryview, dest: memoryview) -> None:
    """Decompress a chunk's records into ``dest`` (exactly its uncompressed size)."""
    if compression == "":
        dest[:] = data
        return
    if compression == "zstd":
        import zstandard  # noqa: PLC0415

        reader = zstandard.ZstdDecompressor().stream_reader(data)
        done = 0
        while done < len(dest):
            got = reader.readinto(dest[done:])
            if not got:
                msg = "a zstd chunk is shorter than its index says"
                raise ValueError(msg)
            done += got
        return
    dest[:] = _decompress(compression, bytes(data), len(dest))


def _scan(records: bytes, wanted: set[int]) -> dict[int, list[int]]:
    """Offsets of the message records of ``wanted`` channels, record by record (no index)."""
    out: dict[int, list[int]] = {c: [] for c in wanted}
    pos, end = 0, len(records)
    unpack = struct.unpack_from
    while pos + 9 <= end:
        op = records[pos]
        (length,) = unpack("<Q", records, pos + 1)
        if op == _OP_MESSAGE:
            (cid,) = unpack("<H", records, pos + 9)
            if cid in out:
                out[cid].append(pos)
        pos += 9 + length
    return out


def _index_offsets(block: bytes, base: int, offsets: dict[int, int], wanted: set[int]) -> dict[int, np.ndarray] | None:
    """Offsets (in the decompressed records) of each wanted channel's messages, from the chunk's
    message index records (None: the chunk has none for some wanted channel it holds)."""
    out = {}
    for cid in wanted:
        at = offsets.get(cid)
        if at is None:
            continue
        pos = at - base
        if pos < 0 or pos + 15 > len(block) or block[pos] != _OP_MESSAGE_INDEX:
            return None
        (n_bytes,) = struct.unpack_from("<I", block, pos + 11)
        pairs = np.frombuffer(block, dtype=np.dtype([("t", "<u8"), ("o", "<u8")]), count=n_bytes // 16,
                              offset=pos + 15)
        out[cid] = np.sort(pairs["o"].astype(np.int64))
    return out


class _Gather:
    """Fixed-width byte blocks at many positions of one buffer, each copied whole.

    The buffer is seen as overlapping items of ``width`` bytes, one starting at every byte (a
    ``V<width>`` array with a stride of 1); indexing it with the positions copies each block with
    one memcpy, not byte by byte. The buffer is padded so that every block lies inside it.
    """

    PAD = 64

    def __init__(self, buf: np.ndarray | bytes | bytearray) -> None:
        self.big = memoryview(buf).cast("B") if isinstance(buf, np.ndarray) else buf  # the last PAD bytes: padding

    def blocks(self, starts: np.ndarray, width: int) -> np.ndarray:
        """``(n, width)`` ``uint8``: the bytes at ``starts[j] .. starts[j] + width``."""
        items = np.ndarray(shape=(len(self.big) - width + 1,), dtype=f"V{width}", buffer=self.big, strides=(1,))
        return items[starts].view(np.uint8).reshape(starts.size, width)


def _decode_fixed(g: _Gather, at: np.ndarray, layout: tuple[tuple[str, str], ...],
                  want: Sequence[str] | None = None) -> dict[str, np.ndarray] | None:
    """The fields ``want`` (default: all) of the message records at ``at``, ``t_ns`` and ``plant``;
    None when some message is too short for its layout (the caller decodes them one by one).

    One gather per ``header.frame_id`` length (one in a run: the plant's frame), each block the
    record's head and its CDR body; the fields are read in place (strided views of the blocks)."""
    n = at.size
    out: dict[str, np.ndarray] = {}
    plant = np.zeros(n, dtype=bool)
    pending = None  # indices of the messages not decoded yet (None: all)
    fl = int(np.frombuffer(g.big, dtype="<u4", count=1, offset=int(at[0]) + _MESSAGE_HEAD + 12)[0]) if n else 1
    while True:
        sel_at = at if pending is None else at[pending]
        body, width = _dtype(layout, fl)
        names = ["length", "frame_len", "sec", "nanosec", *[f for f in body.names[3:] if want is None or f in want]]
        offsets = [1, *(_MESSAGE_HEAD + body.fields[f][1] for f in names[1:])]
        formats = ["<u8", *(body.fields[f][0] for f in names[1:])]
        dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": _MESSAGE_HEAD + width})
        rec = g.blocks(sel_at, dt.itemsize)
        view = rec.view(dt).reshape(-1)
        mine = view["frame_len"] == fl
        if fl < 1 or np.any(mine & (view["length"].astype(np.int64) - (_MESSAGE_HEAD - 9) < width)):
            return None
        is_plant = np.zeros(sel_at.size, dtype=bool)
        for name in PLANT_FRAMES:
            raw = name.encode()
            if len(raw) == fl - 1:
                text = rec[:, _MESSAGE_HEAD + 16:_MESSAGE_HEAD + 16 + len(raw)]
                is_plant |= np.all(text == np.frombuffer(raw, dtype=np.uint8), axis=1) if raw else True
        if pending is None and bool(mine.all()):
            for name in names[2:]:
                out[name] = view[name]
            plant = is_plant
            break
        idx = np.flatnonzero(mine) if pending is None else pending[mine]
        for name in names[2:]:
            if name not in out:
                out[name] = np.zeros(n, dtype=view.dtype.fields[name][0])
            out[name][idx] = view[name][mine]
        plant[idx] = is_plant[mine]
        rest = np.flatnonzero(~mine) if pending is None else pending[~mine]
        if not rest.size:
            break
        pending = rest
        fl = int(view["frame_len"][~mine][0])
    out["t_ns"] = out.pop("sec").astype(np.int64) * NS_PER_S + out.pop("nanosec").astype(np.int64)
    out["plant"] = plant
    for name in want or ():  # a field this version of the message does not have: NaN (not given)
        if name not in out:
            out[name] = np.full(n, np.nan)
    return out


def iter_batches(index: BagIndex, topics: Sequence[str], *, batch_bytes: int = 48 << 20,
                 progress: Callable[[int, int], None] | None = None,
                 chunk_filter: Callable[[Any], bool] | None = None,
                 raw_topics: Sequence[str] = (), fields: dict[str, Sequence[str]] | None = None) -> Iterator[Batch]:
    """The messages of ``topics``, a batch of consecutive chunks at a time (about ``batch_bytes`` of
    records each), in file order. ``progress(chunks done, chunks)`` after each chunk;
    ``chunk_filter(chunk_index)`` may skip chunks (by their log-time range); ``raw_topics`` (some of
    ``topics``) come undecoded; ``fields[topic]`` names the fields of a fixed-layout topic to decode
    (default: all). The chunks of a batch are decoded together: numpy's cost per call
    is paid once a batch, not once a chunk."""
    raw_ids = {cid for cids in index.ids(raw_topics).values() for cid in cids}
    ids = index.ids(topics)
    wanted = {cid for cids in ids.values() for cid in cids}
    chunks = [c for c in index.chunks if chunk_filter is None or chunk_filter(c)]
    # Batches of consecutive chunks, about batch_bytes of records each, decompressed into one buffer.
    plan: list[list[tuple[int, Any, set[int]]]] = [[]]
    size = 0
    for ordinal, ci in enumerate(chunks):
        holds = wanted & set(ci.message_index_offsets) if ci.message_index_offsets else wanted
        plan[-1].append((ordinal, ci, holds))
        size += ci.uncompressed_size if holds else 0
        if size >= batch_bytes:
            plan.append([])
            size = 0
    # Decompression (zstd lets go of the GIL) runs on worker threads, a batch ahead of the decoding.
    # The file is mapped, not read: the chunks are decompressed from the page cache in place.
    with open(index.path, "rb") as f, ThreadPoolExecutor(max_workers=DECOMPRESS_THREADS) as pool:
        mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        whole = memoryview(mapped)

        def start(batch: list[tuple[int, Any, set[int]]]) -> tuple[np.ndarray, list[Any]]:
            total = sum(ci.uncompressed_size for _o, ci, holds in batch if holds)
            buf = np.empty(total + _Gather.PAD, dtype=np.uint8)  # not zeroed: every byte read is written first
            buf[total:] = 0
            view = memoryview(buf)
            jobs, base = [], 0
            for ordinal, ci, holds in batch:
                if not holds:
                    jobs.append((ordinal, None, 0))
                    continue
                block = whole[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length + ci.message_index_length]
                dest = view[base:base + ci.uncompressed_size]
                jobs.append((ordinal, pool.submit(_prepare, block, ci, holds, dest), base))
                base += ci.uncompressed_size
            return buf, jobs

        ahead = start(plan[0])
        for k in range(len(plan)):
            buf, jobs = ahead
            if k + 1 < len(plan):
                ahead = start(plan[k + 1])
            parts: list[tuple[int, int, dict[int, np.ndarray]]] = []  # (base in buf, key base, offsets)
            for ordinal, fut, base in jobs:
                if fut is not None:
                    parts.append((base, ordinal << 32, fut.result()))
                if progress is not None:
                    progress(ordinal + 1, len(chunks))
            yield _decode_batch(index, buf, parts, raw_ids, fields)


def _prepare(block: bytes, ci: Any, holds: set[int], dest: memoryview) -> dict[int, np.ndarray]:
    """Decompress a chunk's records into ``dest``; the offsets of the wanted channels' messages in them."""
    compression, data, usize = _chunk_payload(block)
    if usize != len(dest):
        msg = "a chunk's size differs from its index's"
        raise ValueError(msg)
    _decompress_into(compression, data, dest)
    offsets = _index_offsets(block, ci.chunk_start_offset, ci.message_index_offsets, holds) \
        if ci.message_index_length else None
    if offsets is None:
        offsets = {c: np.asarray(v, dtype=np.int64) for c, v in _scan(bytes(dest), holds).items()}
    return offsets


def _decode_batch(index: BagIndex, buf: np.ndarray, parts: list[tuple[int, int, dict[int, np.ndarray]]],
                  raw_ids: set[int] = frozenset(),  # type: ignore[assignment]
                  fields: dict[str, Sequence[str]] | None = None) -> Batch:
    """Decode the wanted channels of the chunks in ``parts`` at once (their records side by side in
    ``buf``, each at its base)."""
    from fxts_analysis.cdr_plain import parser_for  # noqa: PLC0415

    out = Batch(chunks=len(parts))
    fields = fields or {}
    if not parts:
        return out
    g = _Gather(buf)
    big = g.big
    channels = sorted({cid for p in parts for cid in p[2]})
    for cid in channels:
        offs = [p[2][cid] + p[0] for p in parts if cid in p[2] and p[2][cid].size]
        if not offs:
            continue
        at = np.concatenate(offs)
        keys = np.concatenate([p[1] + p[2][cid] for p in parts if cid in p[2] and p[2][cid].size])
        ch = index.channels[cid]
        if ch.layout is not None and cid not in raw_ids:
            cols = _decode_fixed(g, at, ch.layout, fields.get(ch.topic))
            if cols is not None:
                cols["key"] = keys
                prev = out.fixed.get(ch.topic)
                out.fixed[ch.topic] = cols if prev is None else _join(prev, cols)
                continue
        lengths = g.blocks(at + 1, 8).view("<u8").reshape(-1).astype(np.int64) - (_MESSAGE_HEAD - 9)
        starts = at + _MESSAGE_HEAD
        if cid in raw_ids:
            out.raw.setdefault(ch.topic, []).extend(
                (k, bytes(big[s:s + ln])) for s, ln, k in zip(starts.tolist(), lengths.tolist(), keys.tolist()))
            continue
        parse = parser_for(ch.type_name, ch.schema)
        items = out.decoded.setdefault(ch.topic, [])
        if parse is not None:
            try:
                items.extend((k, parse(big, s)) for s, k in zip(starts.tolist(), keys.tolist()))
                continue
            except (struct.error, IndexError, UnicodeDecodeError):
                del items[:]
        decoder = _generic_decoder(ch)
        items.extend((k, decoder(bytes(big[s:s + ln]))) for s, ln, k in zip(starts.tolist(), lengths.tolist(),
                                                                           keys.tolist()))
    for group in (*out.decoded.values(), *out.raw.values()):
        group.sort(key=lambda kv: kv[0])
    return out


def _join(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Two channels of one topic, in recorded order."""
    merged = {k: np.concatenate((a[k], b[k])) for k in a}
    order = np.argsort(merged["key"], kind="stable")
    return {k: v[order] for k, v in merged.items()}


_DECODERS: dict[tuple[str, str], Any] = {}


def _generic_decoder(ch: ChannelInfo) -> Callable[[bytes], Any]:
    """``mcap_ros2``'s decoder of the channel's schema (any ros2msg type)."""
    key = (ch.type_name, ch.schema)
    decoder = _DECODERS.get(key)
    if decoder is None:
        from mcap_ros2.decoder import DecoderFactory  # noqa: PLC0415

        decoder = _DECODERS[key] = DecoderFactory().decoder_for("cdr", _Schema(ch.id, ch.type_name, ch.schema))
    return decoder


@dataclass
class _Schema:
    id: int
    name: str
    text: str
    encoding: str = "ros2msg"

    @property
    def data(self) -> bytes:
        return self.text.encode()
