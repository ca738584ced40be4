"""What the nodes' final /diagnostics promise: their publish counts, against what was recorded.

A node's last /diagnostics carries ``final`` and its ``published:<topic>`` counts
(:mod:`fxts_ros.diagnostic_keys`); a stopping recorder keeps draining while what they promise on a
recorded topic exceeds what it holds (foreign publishers only add to the recorded side).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

from rclpy.serialization import deserialize_message

from fxts_ros.diagnostic_keys import COMPLETE, FINAL, published_counts

__all__ = ["FinalCounts"]


class FinalCounts:
    """The final publish counts of every node whose final /diagnostics was recorded."""

    def __init__(self) -> None:
        self._by_node: dict[str, dict[str, int]] = {}
        self._finished: set[str] = set()

    def note(self, data: bytes, cls: Any) -> None:
        """Read a /diagnostics message (about 1 Hz: decoding is cheap); keep its final counts."""
        try:
            msg = deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 - a foreign, malformed message must not stop the recording
            return
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if FINAL in values or COMPLETE in values:
                self._by_node[st.name] = published_counts(values)
                if FINAL in values:
                    self._finished.add(st.name)

    def nodes(self) -> list[str]:
        """The nodes (status names) that finished (their last diagnostics said ``final``)."""
        return sorted(self._finished)

    def complete(self) -> list[str]:
        """The nodes whose counts are complete: finished, or deactivated (``complete``)."""
        return sorted(self._by_node)

    def owed(self, recorded_counts: Mapping[str, int], *, recorded: Collection[str]) -> dict[str, int]:
        """``{topic: missing}`` on the topics of ``recorded`` where the promises exceed ``recorded_counts``."""
        promised: dict[str, int] = {}
        for counts in self._by_node.values():
            for name, n in counts.items():
                promised[name] = promised.get(name, 0) + n
        return {name: n - recorded_counts.get(name, 0) for name, n in promised.items()
                if name in recorded and n > recorded_counts.get(name, 0)}
