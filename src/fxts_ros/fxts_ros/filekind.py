"""What a file is, from its first bytes (ROS-free): one line for a file given in another's place.

``--scenario run.mcap`` or ``replay report.md`` are mistakes of the hand, not of the file; the
tools say what the file looks like instead of quoting a decoder's error.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["MCAP_MAGIC", "describe", "looks_like"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_MAGIC = (
    (b"\x89MCAP", "an MCAP bag"),
    (b"\x89PNG", "a PNG image"),
    (b"%PDF", "a PDF document"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"PK\x03\x04", "a zip archive"),
    (b"\x7fELF", "a program (ELF)"),
    (b"SQLite format 3\x00", "an SQLite database (a rosbag2 .db3 bag?)"),
    (b"\x93NUMPY", "a NumPy array"),
)


def looks_like(data: bytes) -> str | None:
    """What a file that is not text looks like (``an MCAP bag``, ``not UTF-8 text: byte 0x89 at
    position 0``), or None for UTF-8 text."""
    for magic, what in _MAGIC:
        if data.startswith(magic):
            return what
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return f"not UTF-8 text: byte 0x{data[exc.start]:02x} at position {exc.start}"
    if "\x00" in text:
        return f"binary data: a NUL byte at position {text.index(chr(0))}"
    return None


def describe(path: Path) -> str:
    """``it looks like a PNG image``, ``it is empty``, ``it is text`` (for a file that is not what a tool wants)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError as exc:
        return f"it cannot be read: {exc.strerror or exc}"
    if not head:
        return "it is empty"
    what = looks_like(head)
    if what is None:
        # A cut in the middle of a multi-byte character at the end of the sample is still text.
        return "it is text"
    return ("it is " if what.startswith(("not ", "binary")) else "it looks like ") + what
