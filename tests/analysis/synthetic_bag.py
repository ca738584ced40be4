"""Small hand-made MCAP files in the recorder's convention, for tests of what reads them."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mcap.writer import Writer
from rclpy.serialization import serialize_message

from fxts_bag import msgdefs


@contextmanager
def bag(path: Path, channels: Sequence[tuple[str, str]]) -> Iterator[Callable[[str, Any], None]]:
    """Write ``path`` with one channel per ``(topic, type name)``; yields ``add(topic, msg)``,
    which stamps each message with the next integer log and publish time."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        chans = {}
        for topic, type_name in channels:
            sid = w.register_schema(type_name, "ros2msg", msgdefs.schema_text(type_name).encode())
            chans[topic] = w.register_channel(topic, "cdr", sid, {"offered_qos_profiles": ""})
        t = 0

        def add(topic: str, msg: Any) -> None:
            nonlocal t
            t += 1
            w.add_message(chans[topic], log_time=t, publish_time=t, data=serialize_message(msg))

        yield add
        w.finish()
