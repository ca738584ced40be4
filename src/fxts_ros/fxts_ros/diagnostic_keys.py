"""The keys of a node's /diagnostics that other tools read (ROS-free: the summary imports it).

Every message carries ``published:<topic>`` counts of what the node sent; its last one also
carries ``final`` (its counts are then complete: a killed node never sends one). A managed node
that is deactivated sends ``complete`` instead: its counts are complete for as long as it stays
inactive (a node on another host, released at the end of a run, never sends ``final`` into it).
"""

from __future__ import annotations

from collections.abc import Mapping

FINAL = "final"
COMPLETE = "complete"
PUBLISHED = "published:"


def published_key(topic: str) -> str:
    return f"{PUBLISHED}{topic}"


def published_counts(values: Mapping[str, str]) -> dict[str, int]:
    """``{absolute topic: count}`` from a status's key/values (a count that is not a number,
    from a foreign publisher, is skipped)."""
    counts: dict[str, int] = {}
    for key, value in values.items():
        if not key.startswith(PUBLISHED):
            continue
        name = key[len(PUBLISHED):]
        try:
            counts[name if name.startswith("/") else "/" + name] = int(float(value))
        except ValueError:
            continue
    return counts
