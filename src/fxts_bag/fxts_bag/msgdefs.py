"""Message definitions as rosbag2 writes them into MCAP schemas (encoding ``ros2msg``).

The text of a type is its ``.msg`` file followed, for every type it depends on (recursively,
found by parsing the field types), by a line of 80 ``=``, a line ``MSG: pkg/Type`` and that
type's ``.msg``. Readers (mcap_ros2, rosbags, Foxglove, PlotJuggler) refuse a schema that leaves
a dependency out. ROS-free: the ``.msg`` files are read from ``<prefix>/share/<pkg>/msg/``.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = ["MsgDefError", "dependencies", "prefixes", "schema_text", "type_hash"]

PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string wstring".split()
)
SEPARATOR = "=" * 80
_ARRAY = re.compile(r"\[[^\]]*\]$")
_BOUNDED_STRING = re.compile(r"^(w?string)<=\d+$")


class MsgDefError(LookupError):
    """A message definition (or one of its dependencies) could not be found."""


def prefixes() -> list[Path]:
    """Ament prefixes to search: ``AMENT_PREFIX_PATH``, then this interpreter's prefix (the venv)."""
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    return out


def _split_type(full: str) -> tuple[str, str]:
    parts = full.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    msg = f"not a message type name (pkg/msg/Type): {full!r}"
    raise MsgDefError(msg)


def msg_file(pkg: str, name: str, search: Iterable[Path] | None = None) -> Path:
    """Path of ``pkg/msg/name.msg`` in the first prefix holding it."""
    for prefix in search if search is not None else prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    msg = f"no definition of {pkg}/msg/{name} (looked in share/{pkg}/msg of {[str(p) for p in prefixes()]})"
    raise MsgDefError(msg)


def field_types(text: str, pkg: str) -> list[str]:
    """Non-primitive field types of one ``.msg`` text, as ``pkg/Type``, in order of appearance."""
    out: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # a constant (TYPE NAME=VALUE) or something that is not a field
        base = _ARRAY.sub("", parts[0])
        if base in PRIMITIVES or _BOUNDED_STRING.match(base):
            continue
        if base == "Header":
            dep = "std_msgs/Header"
        elif "/" in base:
            dep_pkg, dep_name = _split_type(base)
            dep = f"{dep_pkg}/{dep_name}"
        else:
            dep = f"{pkg}/{base}"
        if dep not in out:
            out.append(dep)
    return out


def dependencies(type_name: str, search: Iterable[Path] | None = None) -> list[str]:
    """Every type ``type_name`` depends on, recursively, depth first, each once (``pkg/Type``)."""
    search = list(search) if search is not None else prefixes()
    seen: list[str] = []

    def visit(pkg: str, name: str) -> None:
        text = msg_file(pkg, name, search).read_text()
        for dep in field_types(text, pkg):
            if dep not in seen:
                seen.append(dep)
                visit(*_split_type(dep))

    visit(*_split_type(type_name))
    return seen


def schema_text(type_name: str, search: Iterable[Path] | None = None) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``type_name`` (``pkg/msg/Type``)."""
    search = list(search) if search is not None else prefixes()
    pkg, name = _split_type(type_name)
    parts = [msg_file(pkg, name, search).read_text().rstrip("\n")]
    for dep in dependencies(type_name, search):
        dep_pkg, dep_name = _split_type(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n" + msg_file(dep_pkg, dep_name, search).read_text().rstrip("\n"))
    return "\n".join(parts) + "\n"


def type_hash(type_name: str, search: Iterable[Path] | None = None) -> str:
    """The type's RIHS01 hash as rosidl generated it (``share/<pkg>/msg/<Type>.json``), which
    rosbag2 writes into a channel's ``topic_type_hash``; empty when it cannot be found."""
    try:
        pkg, name = _split_type(type_name)
        path = msg_file(pkg, name, search).with_suffix(".json")
        hashes = json.loads(path.read_text())["type_hashes"]
    except (MsgDefError, OSError, ValueError, KeyError, TypeError):
        return ""
    wanted = f"{pkg}/msg/{name}"
    return next((h["hash_string"] for h in hashes if h.get("type_name") == wanted), "")
