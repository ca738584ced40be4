"""A node's parameter table, one :class:`Param` row per parameter (ROS-free).

The table is plain data, so that what a node accepts is known without ROS: the scenario files
are checked against it before anything starts, and the sweeps read the defaults from it.
:mod:`fxts_ros.params` declares a table on a node.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Param", "configure_time_names"]


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default, description (with unit), and whether it may change live."""

    name: str
    default: Any
    description: str
    read_only: bool = True
    """Not live: fixed for good (a plain node) or until the next configure (a managed node)."""
    min_value: float | None = None
    max_value: float | None = None
    type: str | None = None
    """For a parameter with no default (``default`` None): its ROS type, e.g. ``string_array``."""


def configure_time_names(table: Sequence[Param]) -> frozenset[str]:
    """The rows of ``table`` that a managed node reads at configure."""
    return frozenset(p.name for p in table if p.read_only)
