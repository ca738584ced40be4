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
import dataclasses
import json
import math
import os
import signal
import sys
import time
from typing import Any

import yaml

from fxts_analysis import scenarios
from fxts_analysis.progress import Progress, RateWindow
from fxts_bag.foxglove_bridge import check_port
from fxts_bringup.bring_up import RunFailed, bring_up, release_remote
from fxts_bringup.processes import Group, ros_env
from fxts_bringup.run_plan import Plan, Processes
from fxts_bringup.run_options import CONTAINER_EXE, Options, check_namespace, composition
from fxts_bringup.recorder_watch import RecorderState, RecorderWatch
from fxts_bringup.run_outputs import repair_in_place, say, write_outputs, write_summary
from fxts_bringup.rundir import prepare_output_dir
from fxts_ros.domain import EPHEMERAL_PORT_IDS, DomainInUse, check_domain_id, reserve_domain_id
from fxts_ros.graph import GRAPH, Graph
from fxts_ros.stop import StopSignals
from fxts_ros.workspace import node_executable

RECORDER_READY_TIMEOUT_S = 90.0
"""A safety net for a recorder that hangs: a composed process imports everything first, which took
over 20 s on a two-core machine at a load of 7."""
STOP_TIMEOUT_S = 15.0
RECORDER_STOP_TIMEOUT_S = 120.0
RECORDER_CHUNK_BYTES = 256 << 10
"""MCAP chunk size: a recorder killed mid-run loses at most its unwritten chunk (see repair)."""
INTERRUPTED = "interrupted"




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
            if opts.plots:  # matplotlib imported by the figures' workers while the graph runs
                from fxts_analysis.outputs import warm_figures  # noqa: PLC0415

                warm_figures()
            procs = _start(group, plan, env=env, stop=stop)
            if plan.remote:
                say(f"{', '.join(plan.remote)} joined from another host")
            _say_live_view(plan)
            try:
                failure = _monitor(procs, plan, stop=stop, quiet=opts.quiet)
                if failure is not None:
                    say(f"stopping the run: {failure}")
            finally:
                wall_time_s = time.monotonic() - procs.started_at
                released = release_remote(procs, plan)
                failure = _stop(procs, plan.graph, failure=failure or released)
        except RunFailed as exc:
            failure = str(exc)
    return _report(plan, failure=failure, interrupted=stop.requested, wall_time_s=wall_time_s, plots=opts.plots)


def _prepare(opts: Options) -> Plan:
    """Validate everything and write ``params.yaml``, before any process starts.

    Raises ScenarioError, FileNotFoundError (an entry point is not installed) or ValueError.
    """
    scenario = scenarios.load(opts.scenario, overrides=opts.overrides, duration_s=opts.duration_s,
                              mode=opts.mode, graph=opts.graph)
    if scenario.graph is not opts.graph:  # the scenario asked for more nodes (fxts_launch.estimator)
        opts = dataclasses.replace(opts, graph=scenario.graph)
    processes = composition(opts)
    for role, target in opts.components.items():
        _check_component(role, target, remote=opts.remote, graph=opts.graph)
    if opts.domain_id is not None:
        check_domain_id(opts.domain_id)
    check_namespace(opts.namespace)
    if opts.timeout_s is not None and not (math.isfinite(opts.timeout_s) and opts.timeout_s > 0):
        msg = f"--timeout must be a positive number of seconds of wall time, got {opts.timeout_s:g}"
        raise ValueError(msg)
    if opts.plots:  # a bad FXTS_FIGURE_WORKERS is refused now, not after the run (where it cost the summary)
        from fxts_analysis.figure_pool import default_workers  # noqa: PLC0415

        default_workers()
    if opts.foxglove is not None:
        check_port(opts.foxglove)  # BridgeError (a ValueError): a busy port stops nothing that ran
        if not (math.isfinite(opts.foxglove_max_hz) and opts.foxglove_max_hz >= 0):
            msg = f"--foxglove-rate must be a number of messages per second >= 0, got {opts.foxglove_max_hz:g}"
            raise ValueError(msg)
    out = opts.out
    prepare_output_dir(out, force=opts.force)
    bag = out / "run.mcap"
    params = out / "params.yaml"
    params.write_text(f"# generated by launch.py from {scenario.source}\n" + scenario.params_yaml())
    ns = opts.namespace
    node_params = params
    if ns != "/":
        node_params = out / "node_params.yaml"
        node_params.write_text(f"# params.yaml for the nodes under {ns}\n" + scenario.params_yaml(ns))
    # The recorder's own parameters go in a file of their own: params.yaml stays a scenario that
    # ``--scenario DIR/params.yaml`` runs again.
    recorder_params = out / "recorder.yaml"
    recorder_name = opts.graph.recorder.name  # type: ignore[union-attr]
    recorder_key = recorder_name if ns == "/" else f"{ns}/{recorder_name}"
    recorder: dict[str, Any] = {"out": str(bag), "chunk_size": RECORDER_CHUNK_BYTES}
    if opts.remote:  # their final diagnostics come when the launcher releases them, at the end
        recorder["expect_final"] = [f"{ns.rstrip('/')}/{n}" for n in opts.remote]
    if opts.foxglove is not None:  # the recorder serves the live view (fxts_bag.foxglove_bridge)
        recorder |= {"foxglove_port": opts.foxglove, "foxglove_max_hz": float(opts.foxglove_max_hz)}
    if opts.record_guests:
        recorder["record_guests"] = True
    recorder_params.write_text(yaml.safe_dump({recorder_key: {"ros__parameters": recorder}}, sort_keys=False))
    graph = opts.graph
    for role, target in opts.components.items():
        graph = graph.replaced(role, component=target)
    argv: dict[str, list[str]] = {}
    whole = len(processes) == 1 and not opts.remote
    for name, nodes in processes.items():
        role = graph[nodes[0]]
        if len(nodes) == 1 and role.component == opts.graph[role.name].component and role.package and role.executable:
            cmd = [str(node_executable(role.package, role.executable))]  # the node's own entry point
        else:
            cmd = [str(node_executable(*CONTAINER_EXE)), *(["--whole-graph"] if whole else [])]
            # Named with its class where it is not the default graph's: the container then hosts it.
            cmd += [n if n in GRAPH and graph[n].component == GRAPH[n].component else f"{n}={graph[n].component}"
                    for n in nodes]
        remap = ["-r", f"__ns:={ns}"] if ns != "/" else []
        for node in nodes:  # the graph's own remappings of each node (rcl's NODE:FROM:=TO)
            remap += [a for frm, to in graph[node].remaps for a in ("-r", f"{node}:{frm}:={to}")]
        argv[name] = [*cmd, "--ros-args", *remap, "--params-file", str(node_params),
                      "--params-file", str(recorder_params)]
    timeout_s = opts.timeout_s if opts.timeout_s is not None else 60.0 + 60.0 * scenario.duration_s
    return Plan(scenario=scenario, numbers=scenario.numbers(), processes=processes, argv=argv, out=out, bag=bag,
                 params=params, status=RecorderWatch(namespace=opts.namespace), timeout_s=timeout_s,
                 namespace=opts.namespace, remote=tuple(opts.remote), graph=graph)


def _check_component(role: str, target: str, *, remote: list[str], graph: Graph) -> None:
    """Raise ValueError (one line) unless ``--component role=target`` can be hosted in this run."""
    from fxts_bringup.container_main import load  # noqa: PLC0415 - imports rclpy
    from fxts_ros.managed import ManagedComponent  # noqa: PLC0415

    if role in remote:
        msg = f"--component {role}=...: --remote puts {role} on another host"
        raise ValueError(msg)
    _role, cls = load(f"{role}={target}")  # SpecError (a ValueError) names what cannot be hosted
    if role in graph.managed and not issubclass(cls, ManagedComponent):
        msg = (f"--component {role}={target}: {role} is a managed node (the run configures and activates it): "
               "subclass fxts_ros.managed.ManagedComponent, not Component")
        raise ValueError(msg)


def _start(group: Group, plan: Plan, *, env: dict[str, str], stop: StopSignals) -> Processes:
    """The recorder's process, then (once it is ready) the others. Raises RunFailed."""
    logs = plan.out / "logs"
    procs = Processes(host={n: p for p, nodes in plan.processes.items() for n in nodes},
                      plant_name=plan.graph.plant.name)
    first = procs.host[plan.graph.recorder.name]  # type: ignore[union-attr]
    # Subscribed before the recorder exists: its READY (and everything after) reaches the launcher.
    plan.status.connect(int(env["ROS_DOMAIN_ID"]), env=env)
    recorder = procs.processes[first] = group.start(first, plan.argv[first], env=env, log_dir=logs)
    ready = plan.status.wait_for(lambda st: st.state in ("ready", "recording", "done"), RECORDER_READY_TIMEOUT_S,
                                 alive=lambda: "stopped" if recorder.returncode is not None or stop.requested else None)
    if ready is None:
        if recorder.returncode is not None:
            msg = (f"{first} exited with code {recorder.returncode} before the recorder was ready "
                   f"(see {recorder.log_path}): {recorder.tail(1)}")
            raise RunFailed(msg)
        msg = f"the recorder was not ready within {RECORDER_READY_TIMEOUT_S:g} s"
        raise RunFailed(msg)
    procs.started_at = time.monotonic()
    for name in plan.processes:  # in start order (composition() orders them by their first node)
        if name != first:
            procs.processes[name] = group.start(name, plan.argv[name], env=env, log_dir=logs)
    bring_up(procs, plan, env=env, stop=stop)
    return procs


def _say_live_view(plan: Plan) -> None:
    """Where the recorder serves the live view, and how to open it (once it is ready)."""
    st = plan.status.latest()
    live = None if st is None else st.live_view
    if live:
        say(f"live view: {live} (Foxglove WebSocket, this machine only)")
        say(f"  in the Foxglove app: Open connection -> Foxglove WebSocket -> {live}; the paper's views: "
            "Layouts -> Import from file -> docs/foxglove/fxts_layout.json")


def _monitor(procs: Processes, plan: Plan, *, stop: StopSignals, quiet: bool) -> str | None:
    """Wait for the plant to finish, showing progress (:mod:`fxts_analysis.progress`: a bar on a
    terminal, a line a second elsewhere). Returns a failure or None."""

    with Progress(plan.scenario.duration_s, label="t", unit="s sim", count_text=lambda v: f"{v:.3f}",
                  total_text=f"{plan.scenario.duration_s:g}", prefix="[launch] ") as progress:
        return _watch(procs, plan, stop=stop, progress=None if quiet else progress)


STATUS_POLL_S = 0.2
"""How often the recorder's newest status is taken for the progress and the plant's end (it
publishes one every 0.1 s)."""


class WallClock:
    """How far a realtime run's simulated time falls behind the wall clock, as the progress shows it:
    both measured from the first status that had a simulated time (the recorder's own clock)."""

    BEHIND_S = 0.01
    """Said once the run is this far behind (a few steps' jitter is not falling behind)."""

    def __init__(self, realtime: bool) -> None:
        self.realtime = realtime
        self._first: tuple[float, float] | None = None

    def text(self, elapsed_s: float, sim_s: float) -> str:
        if not self.realtime:
            return ""
        if self._first is None:
            self._first = (elapsed_s, sim_s)
            return ""
        behind = (elapsed_s - self._first[0]) - (sim_s - self._first[1])
        return f", {behind * 1e3:,.0f} ms behind the wall clock" if behind > self.BEHIND_S else ""


def _show(progress: Any, st: RecorderState | None, waited_s: float, rate: RateWindow,
          wall: WallClock | None = None) -> None:
    """The progress as the recorder's status ``st`` tells it (in realtime, also how far behind the
    wall clock the run is, once it is)."""
    clock_ns = None if st is None else st.clock_ns
    if st is None or clock_ns is None:
        if waited_s >= 1.0:  # said once, and only when the wait is noticeable
            progress.waiting("waiting for the graph to connect")
        return
    sim = clock_ns / 1e9
    # Timed by the recorder's own clock when it made the status (timing by when we take it would
    # add a poll's jitter to each sample). Its last ones come after the shutdown, which is not the
    # loop's speed.
    rtf = rate.add(st.elapsed_s, sim) if st.state == "recording" else rate.rate()
    behind = wall.text(st.elapsed_s, sim) if wall is not None and st.state == "recording" else ""
    progress.update(sim, f"real-time factor {'…' if rtf is None else f'{rtf:.2f}'}{behind}, "
                         f"{st.messages:,} messages recorded")


def _watch(procs: Processes, plan: Plan, *, stop: StopSignals, progress: Any) -> str | None:
    plant = procs.plant
    t0 = time.monotonic()
    next_poll = t0 + STATUS_POLL_S
    rate = RateWindow()
    wall = WallClock(plan.scenario.params[procs.plant_name].get("mode") == "realtime")
    plant_name = f"{plan.namespace.rstrip('/')}/{procs.plant_name}"
    while True:
        code = plant.returncode
        if code is not None:
            if code == 0:
                return None
            return f"{procs.host[procs.plant_name]} exited with code {code} (see {plant.log_path}): {plant.tail(1)}"
        for name, child in procs.processes.items():
            if child is not plant and child.returncode is not None:
                return (f"{name} exited with code {child.returncode} while the run was going "
                        f"(see {child.log_path}): {child.tail(1)}")
        now = time.monotonic()
        if stop.requested:
            return "interrupted (SIGINT/SIGTERM); the recording up to now was kept"
        if now - t0 > plan.timeout_s:
            return f"the run did not finish within {plan.timeout_s:g} s of wall time (--timeout)"
        if (progress is not None or procs.manager is not None) and now >= next_poll:
            next_poll = now + STATUS_POLL_S
            st = plan.status.latest()
            if procs.manager is not None and st is not None and plant_name in st.final:
                # The plant has finished: the nodes on other hosts are released now, so that the
                # recorder (which may be finishing in the plant's process) gets their final counts.
                problem = release_remote(procs, plan)
                if problem is not None:
                    return problem
            if progress is not None:
                _show(progress, st, now - t0, rate, wall)
        time.sleep(0.05)


def _stop(procs: Processes, graph: Graph, *, failure: str | None) -> str | None:
    """SIGINT to every process still running, the recorder's last (it drains and finalises).

    Returns ``failure``, or the first shutdown problem when there was none.
    """
    order: list[str] = []
    for node in graph.stop_order:
        name = procs.host.get(node)
        if name is not None and name not in order:
            order.append(name)
    recorder = order.pop(order.index(procs.host[graph.recorder.name]))  # type: ignore[union-attr]
    for name in order:
        procs.processes[name].signal(signal.SIGINT)
    # A plant alone in its process exits 1 after its own failure, which _monitor reported already.
    plant = procs.plant_name
    plant_alone = [n for n, p in procs.host.items() if p == procs.host[plant]] == [plant]
    for name in [*order, recorder]:
        child = procs.processes[name]
        timeout_s = RECORDER_STOP_TIMEOUT_S if name == recorder else STOP_TIMEOUT_S
        code = child.stop(timeout_s)
        if failure is not None:
            continue
        if child.killed:
            failure = f"{name} did not stop within {timeout_s:g} s of SIGINT and was killed"
        elif code not in (0, -signal.SIGINT) and not (plant_alone and child is procs.plant):
            failure = f"{name} exited with code {code} at shutdown (see {child.log_path}): {child.tail(1)}"
    return failure


def _report(plan: Plan, *, failure: str | None, interrupted: bool, wall_time_s: float, plots: bool) -> int:
    """Finalise (or repair) the recording, write the summary and plots; the exit code of the run."""
    bag = plan.bag
    rec_status = plan.status.latest()
    plan.status.close()
    done = rec_status is not None and rec_status.state == "done"
    aborted = None if failure is None else (INTERRUPTED if interrupted else failure)
    finalised = bag.exists() and done
    if bag.exists() and not finalised:
        finalised = repair_in_place(bag)
        if failure is None:
            failure = aborted = f"the recorder did not finalise {bag} (repaired: {finalised})"
    if finalised:
        if done:
            say(f"recorded {rec_status.messages} messages on {len(rec_status.counts)} topics")
        try:
            # A run that stopped early gets its figures and report too, for what it has (marked partial).
            write_outputs(bag, plan.out, plan.numbers, wall_time_s=wall_time_s, plots=plots,
                          aborted=aborted, composition=plan.processes, namespace=plan.namespace)
        except KeyboardInterrupt:  # Ctrl-C (again, or for the first time after the run) while the figures were drawn
            print(f"launch.py: interrupted{' again' if interrupted else ''} while writing the outputs: "
                  f"`launch.py report {plan.out}` makes the report and figures", file=sys.stderr)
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
    try:
        summary = json.loads((plan.out / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {}
    at = summary.get("stopped_at_s")
    return "interrupted" + ("" if at is None else f" at t = {at:.4g} s of {plan.scenario.duration_s:g} s simulated")
