"""A run once it is validated (:class:`Plan`) and once its processes are started (:class:`Processes`).

Plain data shared by the launcher and its bring-up (:mod:`fxts_bringup.bring_up`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fxts_analysis import scenarios
from fxts_bringup.processes import Child
from fxts_bringup.recorder_watch import RecorderWatch
from fxts_ros.graph import GRAPH, Graph

__all__ = ["Plan", "Processes"]


@dataclass(frozen=True)
class Plan:
    """A validated run: its scenario, its processes and every path it will write."""

    scenario: scenarios.Scenario
    numbers: scenarios.Numbers
    processes: dict[str, list[str]]
    """``{process name: node names}``, in start order."""
    argv: dict[str, list[str]]
    """The command line of each process."""
    out: Path
    bag: Path
    params: Path
    status: RecorderWatch
    """The recorder's status (``fxts/recorder_status``), followed once the run's domain is known."""
    timeout_s: float
    namespace: str = "/"
    remote: tuple[str, ...] = ()
    """Nodes on other hosts (see :attr:`Options.remote`)."""
    graph: Graph = GRAPH
    """The run's nodes."""


@dataclass
class Processes:
    """The started processes by name, and which one hosts each node."""

    processes: dict[str, Child] = field(default_factory=dict)
    host: dict[str, str] = field(default_factory=dict)
    """``{node name: process name}``."""
    started_at: float = 0.0
    """``time.monotonic()`` just before the nodes were started (the run's wall time counts from it)."""
    manager: Any = None
    """The lifecycle manager, kept while nodes on other hosts must be released at the end."""
    plant_name: str = GRAPH.plant.name

    def of(self, node: str) -> Child:
        return self.processes[self.host[node]]

    @property
    def plant(self) -> Child:
        return self.of(self.plant_name)

