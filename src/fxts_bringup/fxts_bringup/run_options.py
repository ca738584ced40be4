"""What ``launch.py run`` is asked for: its options, and the processes they compose (validated).

:class:`Options` is the command line as data; :func:`composition` turns its composition options
(``--isolated``, ``--group``, ``--remote``) into ``{process name: [node names]}``, for the nodes
of the run's graph (:mod:`fxts_ros.graph`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fxts_bag.foxglove_bridge import DEFAULT_MAX_HZ
from fxts_ros.graph import GRAPH, Graph

__all__ = ["COMPOSED", "CONTAINER_EXE", "Options", "check_namespace", "composition"]

CONTAINER_EXE = ("fxts_bringup", "fxts_container")
COMPOSED = "fxts_container"
"""The process name of the default composition (all nodes in one container)."""

@dataclass
class Options:
    """What ``launch.py run`` was asked for (its command line, see ``launch.py run --help``)."""

    scenario: str
    """``paper1``, ``paper2`` or the path of a ROS 2 parameter-file YAML."""

    out: Path
    """Output directory: ``run.mcap``, ``summary.json``, ``params.yaml``, logs and plots go here."""

    overrides: list[str]
    """``NODE.PARAM=VALUE`` items (``--set``), applied over the scenario's parameters."""

    duration_s: float | None = None
    """Simulated seconds to run; None: the scenario's ``fxts_launch.duration_s``."""

    mode: str | None = None
    """``lockstep`` or ``realtime`` (the plant's pacing); None: the scenario's ``segway_sim.mode``."""

    domain_id: int | None = None
    """ROS domain id (0..232) to run on; None: a free one, reserved for the run and printed."""

    timeout_s: float | None = None
    """Wall-clock limit of the whole run [s]; None: 60 + 60 x the simulated duration."""

    plots: bool = True
    """Write the figures and ``report.md`` after a completed run."""

    quiet: bool = False
    """No progress lines while the run goes (the start and result lines stay)."""

    isolated: bool = False
    """One process per node (as ``ros2 run`` each); default: all in one container."""

    groups: list[list[str]] = field(default_factory=list)
    """Explicit processes (``--group``): each a list of node names; every node exactly once."""

    components: dict[str, str] = field(default_factory=dict)
    """``{node: MODULE:CLASS}`` (``--component``): a class of your own hosted in that role."""

    remote: list[str] = field(default_factory=list)
    """Nodes started on another host (``launch.py node NAME --manual`` there): not started here;
    the run waits for them, sets their parameters, and drives their lifecycle like the others."""

    discovery: str = "localhost"
    """``ROS_AUTOMATIC_DISCOVERY_RANGE`` of the run's processes: ``localhost`` or ``subnet``."""

    peers: list[str] = field(default_factory=list)
    """Hosts to discover besides (``ROS_STATIC_PEERS``): where the remote nodes run."""

    namespace: str = "/"
    """ROS namespace of every node and of the relative topics (``/clock`` and ``/diagnostics``
    stay global); two runs on one domain under different namespaces record only their own."""

    force: bool = False
    """Replace the files of an earlier run in ``out`` (``--force``); without it such a directory
    is refused, so that two runs' files are never mixed."""

    foxglove: int | None = None
    """Port of the live view (``--foxglove``): the recorder serves every topic on
    ``ws://127.0.0.1:PORT`` (0: a free port); None: no live view."""

    foxglove_max_hz: float = DEFAULT_MAX_HZ
    """Live view: messages forwarded per topic and second at most (0: every one)."""

    graph: Graph = GRAPH
    """The nodes of the run (a graph extended with :meth:`Graph.with_role` adds one)."""

    record_guests: bool = False
    """Also record the topics that only nodes of other namespaces publish (a guest's own)."""


def composition(opts: Options) -> dict[str, list[str]]:
    """``{process name: [node names]}`` asked for by ``opts`` (raises ValueError when invalid);
    the nodes of ``opts.remote`` are in no process of this host."""
    graph = opts.graph
    nodes = graph.names  # the run's nodes, in start order
    remote_able = graph.remote_able
    bad = [n for n in opts.remote if n not in remote_able]
    if bad:
        msg = f"--remote {bad[0]}: only {' and '.join(remote_able)} can run on another host"
        raise ValueError(msg)
    local = [n for n in nodes if n not in opts.remote]
    for role in opts.components:
        if role not in nodes:
            msg = f"--component {role}=...: unknown node {role!r} (choose from {', '.join(nodes)})"
            raise ValueError(msg)
    if opts.groups:
        if opts.isolated:
            msg = "--isolated and --group exclude each other"
            raise ValueError(msg)
        named = [n for g in opts.groups for n in g]
        unknown = sorted(set(named) - set(nodes))
        if unknown:
            msg = f"--group: unknown node {', '.join(unknown)} (choose from {', '.join(nodes)})"
            raise ValueError(msg)
        elsewhere = [n for n in named if n in opts.remote]
        if elsewhere:
            msg = f"--group names {elsewhere[0]}, which --remote puts on another host"
            raise ValueError(msg)
        twice = sorted({n for n in named if named.count(n) > 1})
        missing = [n for n in local if n not in named]
        if twice or missing:
            msg = ("--group must name every node exactly once: "
                   + (f"named twice: {', '.join(twice)}; " if twice else "")
                   + (f"missing: {', '.join(missing)}" if missing else "")).rstrip("; ")
            raise ValueError(msg)
        ordered = [sorted(g, key=nodes.index) for g in opts.groups]
        ordered.sort(key=lambda g: nodes.index(g[0]))
        return {(g[0] if len(g) == 1 else f"{COMPOSED}_{k}"): g for k, g in enumerate(ordered, 1)}
    if opts.isolated:
        return {n: [n] for n in local}
    return {COMPOSED: local}


def check_namespace(namespace: str) -> None:
    """Raise ValueError with one line unless ``namespace`` is a valid absolute ROS namespace."""
    from rclpy.exceptions import InvalidNamespaceException  # noqa: PLC0415 - rclpy only when running
    from rclpy.validate_namespace import validate_namespace  # noqa: PLC0415

    try:
        validate_namespace(namespace)
    except InvalidNamespaceException as exc:
        reason = str(exc).splitlines()[0].split(": ", 1)[-1].rstrip(":; ")
        msg = f"--namespace {namespace!r} is not a ROS namespace ({reason}; e.g. /robot1)"
        raise ValueError(msg) from None


