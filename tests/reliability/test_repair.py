"""Repair of an MCAP whose chunk is damaged inside (its CRC fails), not only cut short (no ROS)."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from fxts_bag.repair import is_finalised, repair

N = 600
CHUNK_BYTES = 4096


def _bag(path: Path) -> Path:
    """N messages of 40 bytes each on two channels, uncompressed chunks of about 4 KiB."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=CHUNK_BYTES, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("test/msg/Blob", "ros2msg", b"uint8[] data")
        chans = [w.register_channel(topic=t, message_encoding="cdr", schema_id=sid) for t in ("/a", "/b")]
        for k in range(N):
            w.add_message(chans[k % 2], log_time=1000 + k, publish_time=1000 + k, sequence=k,
                          data=k.to_bytes(4, "little") * 10)
        w.finish()
    return path


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(f).iter_messages(log_time_order=False)]


def _chunks(path: Path) -> list:
    with open(path, "rb") as f:
        return list(make_reader(f).get_summary().chunk_indexes)


def test_a_chunk_with_a_bad_crc_is_skipped_and_every_other_chunk_recovered(tmp_path: Path) -> None:
    original = _bag(tmp_path / "run.mcap")
    data = bytearray(original.read_bytes())
    chunks = _chunks(original)
    assert len(chunks) >= 6
    every = _messages(original)
    bad = chunks[2]
    # One byte flipped in the middle of the chunk's records (a message payload or a record
    # length): the chunk's own framing is intact, its CRC is not.
    data[bad.chunk_start_offset + bad.chunk_length // 2] ^= 0xFF
    # ... and the file cut at the end of chunk 4, as a killed recorder leaves it.
    cut = chunks[4].chunk_start_offset + chunks[4].chunk_length
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data[:cut]))
    assert not is_finalised(damaged)

    fixed = tmp_path / "fixed.mcap"
    result = repair(damaged, fixed)
    assert is_finalised(fixed)
    assert result.damaged_chunks == 1 and result.chunks == 4 and not result.complete
    lost = {(t, lt) for t, lt, _d in every if bad.message_start_time <= lt <= bad.message_end_time}
    kept_expected = [m for m in every if m[1] <= chunks[4].message_end_time and (m[0], m[1]) not in lost]
    got = _messages(fixed)
    assert got == kept_expected  # the same bytes and times, in order, without the damaged chunk's
    assert 0 < len(lost) < len(every) // 3
    assert result.messages == len(got) and sum(result.counts.values()) == len(got)
    assert set(result.counts) == {"/a", "/b"}


def test_an_undamaged_copy_loses_nothing(tmp_path: Path) -> None:
    original = _bag(tmp_path / "run.mcap")
    cut = original.read_bytes()[:-1]  # the footer's last byte missing: every chunk is complete
    (tmp_path / "cut.mcap").write_bytes(cut)
    result = repair(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    assert result.damaged_chunks == 0
    assert _messages(tmp_path / "fixed.mcap") == _messages(original)
    assert result.messages == N


@pytest.mark.parametrize("where", ["first", "last"])
def test_damage_to_the_first_or_last_chunk(tmp_path: Path, where: str) -> None:
    """The first chunk also carries the schema and channel records: when it is damaged, the
    messages of the later chunks have no channel and nothing can be decoded (documented limit
    of the writer's layout); the last one loses only its own messages."""
    original = _bag(tmp_path / "run.mcap")
    data = bytearray(original.read_bytes())
    chunks = _chunks(original)
    bad = chunks[0] if where == "first" else chunks[-1]
    data[bad.chunk_start_offset + bad.chunk_length - 10] ^= 0xFF
    (tmp_path / "damaged.mcap").write_bytes(bytes(data[:-1]))
    result = repair(tmp_path / "damaged.mcap", tmp_path / "fixed.mcap")
    assert result.damaged_chunks == 1
    got = _messages(tmp_path / "fixed.mcap")
    if where == "last":
        assert got == [m for m in _messages(original) if m[1] < bad.message_start_time]
    else:
        assert got == []
