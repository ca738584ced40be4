"""``launch.py run``: the graph on a fresh ROS domain, recorded to MCAP, then summarised and plotted.

Composition: by default one container process hosts the recorder, ``segway_sim``,
``fxts_planner`` and ``fxts_controller`` (``fxts_container``, :mod:`fxts_ros.container`): they
exchange messages in-process and stay visible on their topics to outside tools. ``--isolated``
starts one process per node (each node's own entry point); ``--group`` asks for any grouping.

Order (docs/protocol.md): the recorder's process first (its subscriptions exist before any
publisher), then the others, the plant's first. The plant, the planner and the controller are
managed nodes: the launcher's lifecycle manager (:mod:`fxts_bringup.lifecycle_manager`) waits
for their lifecycle services, configures them, and activates the controller and the planner,
then the plant, which waits for its three state subscribers (in-process ones count at once,
others by discovery). The run ends when the plant stops by
itself after ``duration_s`` of simulated time; its container then finishes every node it hosts.
Processes that remain get SIGINT (each node publishes its final /diagnostics and waits for
acknowledgements), the recorder's last (it drains and finalises).

Faults (docs/reliability.md): a child that dies, a plant timeout or SIGINT/SIGTERM to the
launcher stop the run the same ordered way; the recording so far is finalised (or, when the
recorder itself died, rebuilt by :mod:`fxts_bag.repair`) and summarised with ``aborted`` set
to the reason, and the launcher exits non-zero.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fxts_analysis import scenarios
from fxts_bag.foxglove_bridge import check_port
from fxts_bringup.bring_up import RunFailed, bring_up, release_remote
from fxts_bringup.processes import Child, Group, executable, ros_env
from fxts_analysis.progress import Progress, RateWindow
from fxts_bringup.run_outputs import repair_in_place, say, write_outputs, write_summary
from fxts_bringup.run_options import (
    COMPOSED, CONTAINER_EXE, NODE_EXES, NODES, STOP_ORDER, Options, check_namespace, composition,
)
from fxts_bringup.rundir import prepare_output_dir
from fxts_ros.domain import EPHEMERAL_PORT_IDS, DomainInUse, check_domain_id, reserve_domain_id

RECORDER_READY_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 15.0
RECORDER_STOP_TIMEOUT_S = 120.0
RECORDER_CHUNK_BYTES = 256 << 10
"""MCAP chunk size: a recorder killed mid-run loses at most its unwritten chunk (see repair)."""
INTERRUPTED = "interrupted"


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
    status_path: Path
    timeout_s: float
    namespace: str = "/"
    remote: tuple[str, ...] = ()
    """Nodes on other hosts (see :attr:`Options.remote`)."""


@dataclass
class Graph:
    """The started processes by name, and which one hosts each node."""

    processes: dict[str, Child] = field(default_factory=dict)
    host: dict[str, str] = field(default_factory=dict)
    """``{node name: process name}``."""
    started_at: float = 0.0
    """``time.monotonic()`` just before the nodes were started (the run's wall time counts from it)."""
    manager: Any = None
    """The lifecycle manager, kept while nodes on other hosts must be released at the end."""

    def of(self, node: str) -> Child:
        return self.processes[self.host[node]]

    @property
    def plant(self) -> Child:
        return self.of("segway_sim")


class StopSignals:
    """SIGINT/SIGTERM set :attr:`raised` instead of raising, so the run stops in order; the
    previous handlers come back on exit."""

    def __init__(self) -> None:
        self.raised = False
        self._old: dict[int, Any] = {}

    def _on_signal(self, _signum: int, _frame: object) -> None:
        self.raised = True

    def __enter__(self) -> StopSignals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *_exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def _read_status(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run(opts: Options) -> int:
    """Validate, run, record, summarise. Returns the process exit code (0, 1 failed, 2 invalid, 130
    interrupted)."""
    try:
        plan = _prepare(opts)
    except (scenarios.ScenarioError, FileNotFoundError, ValueError) as exc:
        print(f"launch.py: {exc}", file=sys.stderr)
        return 2
    failure: str | None = None
    wall_time_s = 0.0
    with contextlib.ExitStack() as stack:
        try:
            # The note lets `launch.py topics/echo/hz` find this run's domain (fxts_bag.live).
            note = {"out": str(plan.out.resolve()), "scenario": plan.scenario.name, "pid": os.getpid(),
                    "started": time.time(), "namespace": opts.namespace}
            domain_id = stack.enter_context(reserve_domain_id(opts.domain_id, note=note, namespace=opts.namespace))
        except (DomainInUse, ValueError) as exc:  # the id asked for: the user's input
            print(f"launch.py: {exc}", file=sys.stderr)
            return 2
        except RuntimeError as exc:  # no free id at all
            print(f"launch.py: {exc}", file=sys.stderr)
            return 1
        stop = stack.enter_context(StopSignals())
        sc = plan.scenario
        say(f"scenario {sc.name} ({sc.description or sc.source}); {sc.duration_s:g} s simulated, "
            f"{sc.params['segway_sim']['mode']}, controller {plan.numbers.controller_mode}")
        where = "" if opts.namespace == "/" else f", namespace {opts.namespace}"
        reach = opts.discovery + "".join(f" + {p}" for p in opts.peers)
        say(f"ROS domain id {domain_id} (discovery: {reach}{where}); output in {plan.out}")
        if domain_id in EPHEMERAL_PORT_IDS:
            say(f"note: the DDS ports of domain id {domain_id} lie in Linux's ephemeral port range and can be "
                "taken by other programs; ids 0-101 and 215-232 avoid it")
        try:
            # Entered last, so it exits first: every child still alive is killed before the
            # signal handlers and the domain id are given back.
            group = stack.enter_context(Group())
            env = ros_env(domain_id, discovery=opts.discovery, peers=opts.peers)
            graph = _start(group, plan, env=env, stop=stop)
            if plan.remote:
                say(f"{', '.join(plan.remote)} joined from another host")
            _say_live_view(plan)
            try:
                failure = _monitor(graph, plan, stop=stop, quiet=opts.quiet)
                if failure is not None:
                    say(f"stopping the run: {failure}")
            finally:
                wall_time_s = time.monotonic() - graph.started_at
                released = release_remote(graph, plan)
                failure = _stop(graph, failure=failure or released)
        except RunFailed as exc:
            failure = str(exc)
    return _report(plan, failure=failure, interrupted=stop.raised, wall_time_s=wall_time_s, plots=opts.plots)


def _prepare(opts: Options) -> Plan:
    """Validate everything and write ``params.yaml``, before any process starts.

    Raises ScenarioError, FileNotFoundError (an entry point is not installed) or ValueError.
    """
    scenario = scenarios.load(opts.scenario, overrides=opts.overrides, duration_s=opts.duration_s,
                              mode=opts.mode)
    processes = composition(opts)
    for role, target in opts.components.items():
        _check_component(role, target, remote=opts.remote)
    if opts.domain_id is not None:
        check_domain_id(opts.domain_id)
    check_namespace(opts.namespace)
    if opts.timeout_s is not None and not (math.isfinite(opts.timeout_s) and opts.timeout_s > 0):
        msg = f"--timeout must be a positive number of seconds of wall time, got {opts.timeout_s:g}"
        raise ValueError(msg)
    if opts.foxglove is not None:
        check_port(opts.foxglove)  # BridgeError (a ValueError): a busy port stops nothing that ran
        if not (math.isfinite(opts.foxglove_max_hz) and opts.foxglove_max_hz >= 0):
            msg = f"--foxglove-rate must be a number of messages per second >= 0, got {opts.foxglove_max_hz:g}"
            raise ValueError(msg)
    out = opts.out
    prepare_output_dir(out, force=opts.force)
    bag = out / "run.mcap"
    params = out / "params.yaml"
    status_path = out / ".recorder_status.json"
    status_path.unlink(missing_ok=True)
    params.write_text(f"# generated by launch.py from {scenario.source}\n" + scenario.params_yaml())
    ns = opts.namespace
    node_params = params
    if ns != "/":
        node_params = out / "node_params.yaml"
        node_params.write_text(f"# params.yaml for the nodes under {ns}\n" + scenario.params_yaml(ns))
    # The recorder's own parameters go in a file of their own: params.yaml stays a scenario that
    # ``--scenario DIR/params.yaml`` runs again.
    recorder_params = out / "recorder.yaml"
    recorder_key = "fxts_recorder" if ns == "/" else f"{ns}/fxts_recorder"
    recorder: dict[str, Any] = {"out": str(bag), "status_file": str(status_path), "chunk_size": RECORDER_CHUNK_BYTES}
    if opts.remote:  # their final diagnostics come when the launcher releases them, at the end
        recorder["expect_final"] = [f"{ns.rstrip('/')}/{n}" for n in opts.remote]
    if opts.foxglove is not None:  # the recorder serves the live view (fxts_bag.foxglove_bridge)
        recorder |= {"foxglove_port": opts.foxglove, "foxglove_max_hz": float(opts.foxglove_max_hz)}
    recorder_params.write_text(yaml.safe_dump({recorder_key: {"ros__parameters": recorder}}, sort_keys=False))
    argv: dict[str, list[str]] = {}
    for name, nodes in processes.items():
        if len(nodes) == 1 and nodes[0] not in opts.components:
            cmd = [str(executable(*NODE_EXES[nodes[0]]))]
        else:
            cmd = [str(executable(*CONTAINER_EXE))]
            cmd += [f"{n}={opts.components[n]}" if n in opts.components else n for n in nodes]
        remap = ["-r", f"__ns:={ns}"] if ns != "/" else []
        argv[name] = [*cmd, "--ros-args", *remap, "--params-file", str(node_params),
                      "--params-file", str(recorder_params)]
    timeout_s = opts.timeout_s if opts.timeout_s is not None else 60.0 + 60.0 * scenario.duration_s
    return Plan(scenario=scenario, numbers=scenario.numbers(), processes=processes, argv=argv, out=out, bag=bag,
                 params=params, status_path=status_path, timeout_s=timeout_s, namespace=opts.namespace,
                 remote=tuple(opts.remote))


def _check_component(role: str, target: str, *, remote: list[str]) -> None:
    """Raise ValueError (one line) unless ``--component role=target`` can be hosted in this run."""
    from fxts_bringup.container_main import load  # noqa: PLC0415 - imports rclpy
    from fxts_bringup.lifecycle_manager import MANAGED  # noqa: PLC0415
    from fxts_ros.managed import ManagedComponent  # noqa: PLC0415

    if role in remote:
        msg = f"--component {role}=...: --remote puts {role} on another host"
        raise ValueError(msg)
    _role, cls = load(f"{role}={target}")  # SpecError (a ValueError) names what cannot be hosted
    if role in MANAGED and not issubclass(cls, ManagedComponent):
        msg = (f"--component {role}={target}: {role} is a managed node (the run configures and activates it): "
               "subclass fxts_ros.managed.ManagedComponent, not Component")
        raise ValueError(msg)


def _start(group: Group, plan: Plan, *, env: dict[str, str], stop: StopSignals) -> Graph:
    """The recorder's process, then (once it is ready) the others. Raises RunFailed."""
    logs = plan.out / "logs"
    graph = Graph(host={n: p for p, nodes in plan.processes.items() for n in nodes})
    first = graph.host["fxts_recorder"]
    recorder = graph.processes[first] = group.start(first, plan.argv[first], env=env, log_dir=logs)
    deadline = time.monotonic() + RECORDER_READY_TIMEOUT_S
    while (_read_status(plan.status_path) or {}).get("state") not in ("ready", "recording", "done"):
        if recorder.returncode is not None:
            msg = (f"{first} exited with code {recorder.returncode} before the recorder was ready "
                   f"(see {recorder.log_path}): {recorder.tail(1)}")
            raise RunFailed(msg)
        if time.monotonic() > deadline or stop.raised:
            msg = f"the recorder was not ready within {RECORDER_READY_TIMEOUT_S:g} s"
            raise RunFailed(msg)
        time.sleep(0.02)
    graph.started_at = time.monotonic()
    for name in plan.processes:  # in start order (composition() orders them by their first node)
        if name != first:
            graph.processes[name] = group.start(name, plan.argv[name], env=env, log_dir=logs)
    bring_up(graph, plan, env=env, stop=stop)
    return graph


def _say_live_view(plan: Plan) -> None:
    """Where the recorder serves the live view, and how to open it (once it is ready)."""
    live = (_read_status(plan.status_path) or {}).get("live_view")
    if live:
        say(f"live view: {live} (Foxglove WebSocket, this machine only)")
        say(f"  in the Foxglove app: Open connection -> Foxglove WebSocket -> {live}; the paper's views: "
            "Layouts -> Import from file -> docs/foxglove/fxts_layout.json")


def _monitor(graph: Graph, plan: Plan, *, stop: StopSignals, quiet: bool) -> str | None:
    """Wait for the plant to finish, showing progress (:mod:`fxts_analysis.progress`: a bar on a
    terminal, a line a second elsewhere). Returns a failure or None."""

    with Progress(plan.scenario.duration_s, label="t", unit="s sim", count_text=lambda v: f"{v:.3f}",
                  total_text=f"{plan.scenario.duration_s:g}", prefix="[launch] ") as progress:
        return _watch(graph, plan, stop=stop, progress=None if quiet else progress)


STATUS_POLL_S = 0.2
"""How often the recorder's status file is read for the progress and the plant's end (the
recorder rewrites it every 0.1 s)."""


def _show(progress: Any, st: dict[str, Any], waited_s: float, rate: RateWindow, now: float) -> None:
    """The progress as the recorder's status ``st`` tells it."""
    clock_ns = st.get("clock_ns")
    if clock_ns is None:
        if waited_s >= 1.0:  # said once, and only when the wait is noticeable
            progress.waiting("waiting for the graph to connect")
        return
    sim = clock_ns / 1e9
    # Timed by the recorder's own clock at the write (it rewrites the file every 0.1 s; timing by
    # when we read it would add up to a poll's jitter to each sample). Its last write comes after
    # the shutdown, which is not the loop's speed.
    recording = st.get("state") == "recording"
    rtf = rate.add(float(st.get("wall_elapsed_s", now)), sim) if recording else rate.rate()
    progress.update(sim, f"real-time factor {'…' if rtf is None else f'{rtf:.2f}'}, "
                         f"{st.get('messages', 0):,} messages recorded")


def _watch(graph: Graph, plan: Plan, *, stop: StopSignals, progress: Any) -> str | None:
    plant = graph.plant
    t0 = time.monotonic()
    next_poll = t0 + STATUS_POLL_S
    rate = RateWindow()
    plant_name = f"{plan.namespace.rstrip('/')}/segway_sim"
    while True:
        code = plant.returncode
        if code is not None:
            if code == 0:
                return None
            return f"{graph.host['segway_sim']} exited with code {code} (see {plant.log_path}): {plant.tail(1)}"
        for name, child in graph.processes.items():
            if child is not plant and child.returncode is not None:
                return (f"{name} exited with code {child.returncode} while the run was going "
                        f"(see {child.log_path}): {child.tail(1)}")
        now = time.monotonic()
        if stop.raised:
            return "interrupted (SIGINT/SIGTERM); the recording up to now was kept"
        if now - t0 > plan.timeout_s:
            return f"the run did not finish within {plan.timeout_s:g} s of wall time (--timeout)"
        if (progress is not None or graph.manager is not None) and now >= next_poll:
            next_poll = now + STATUS_POLL_S
            st = _read_status(plan.status_path) or {}
            if graph.manager is not None and plant_name in st.get("final", ()):
                # The plant has finished: the nodes on other hosts are released now, so that the
                # recorder (which may be finishing in the plant's process) gets their final counts.
                problem = release_remote(graph, plan)
                if problem is not None:
                    return problem
            if progress is not None:
                _show(progress, st, now - t0, rate, now)
        time.sleep(0.05)


def _stop(graph: Graph, *, failure: str | None) -> str | None:
    """SIGINT to every process still running, the recorder's last (it drains and finalises).

    Returns ``failure``, or the first shutdown problem when there was none.
    """
    order: list[str] = []
    for node in STOP_ORDER:
        name = graph.host.get(node)
        if name is not None and name not in order:
            order.append(name)
    recorder = order.pop(order.index(graph.host["fxts_recorder"]))
    for name in order:
        graph.processes[name].signal(signal.SIGINT)
    # A plant alone in its process exits 1 after its own failure, which _monitor reported already.
    plant_alone = [n for n, p in graph.host.items() if p == graph.host["segway_sim"]] == ["segway_sim"]
    for name in [*order, recorder]:
        child = graph.processes[name]
        timeout_s = RECORDER_STOP_TIMEOUT_S if name == recorder else STOP_TIMEOUT_S
        code = child.stop(timeout_s)
        if failure is not None:
            continue
        if child.killed:
            failure = f"{name} did not stop within {timeout_s:g} s of SIGINT and was killed"
        elif code not in (0, -signal.SIGINT) and not (plant_alone and child is graph.plant):
            failure = f"{name} exited with code {code} at shutdown (see {child.log_path}): {child.tail(1)}"
    return failure


def _report(plan: Plan, *, failure: str | None, interrupted: bool, wall_time_s: float, plots: bool) -> int:
    """Finalise (or repair) the recording, write the summary and plots; the exit code of the run."""
    bag = plan.bag
    rec_status = _read_status(plan.status_path) or {}
    aborted = None if failure is None else (INTERRUPTED if interrupted else failure)
    finalised = bag.exists() and rec_status.get("state") == "done"
    if bag.exists() and not finalised:
        finalised = repair_in_place(bag)
        if failure is None:
            failure = aborted = f"the recorder did not finalise {bag} (repaired: {finalised})"
    if finalised:
        if rec_status.get("state") == "done":
            say(f"recorded {rec_status.get('messages', 0)} messages on "
                f"{len(rec_status.get('counts', {}))} topics")
        try:
            # A run that stopped early gets its figures and report too, for what it has (marked partial).
            write_outputs(bag, plan.out, plan.numbers, wall_time_s=wall_time_s, plots=plots,
                          aborted=aborted, composition=plan.processes, namespace=plan.namespace)
        except KeyboardInterrupt:  # Ctrl-C again while the figures were drawn
            print(f"launch.py: interrupted again while writing the outputs: `launch.py report {plan.out}` makes "
                  "the report and figures", file=sys.stderr)
            return 130
        except Exception as exc:  # noqa: BLE001 - a broken summary must not hide the run's outcome
            if failure is None:
                failure = aborted = f"the summary of {bag} failed: {type(exc).__name__}: {exc}"
            write_summary(plan.out, {"aborted": aborted, "summary_error": f"{type(exc).__name__}: {exc}"})
    else:
        if failure is None:
            failure = aborted = f"the recorder did not finalise {bag}"
        write_summary(plan.out, {"aborted": aborted, "summary_error": f"no readable recording at {bag}"})
    if failure is not None:
        if interrupted:
            print(f"launch.py: run {_stopped_text(plan)} (SIGINT/SIGTERM); what {plan.out} holds covers the "
                  "partial run", file=sys.stderr)
        else:
            print(f"launch.py: run failed: {failure}", file=sys.stderr)
        return 130 if interrupted else 1
    return 0


def _stopped_text(plan: Plan) -> str:
    """``interrupted at t = 1.2 s of 5 s simulated`` from the summary just written."""
    summary = _read_status(plan.out / "summary.json") or {}
    at = summary.get("stopped_at_s")
    return "interrupted" + ("" if at is None else f" at t = {at:.4g} s of {plan.scenario.duration_s:g} s simulated")
