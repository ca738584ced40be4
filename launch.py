#!/usr/bin/env python3
"""fxts launcher: run the graph and record it, compare runs, replay a bag, inspect a live graph.

    launch.py run --scenario NAME|FILE.yaml --out DIR [--set [NODE.]PARAM=VALUE]...
                  [--duration S] [--mode lockstep|realtime] [--domain-id N] [--namespace NS]
                  [--isolated | --group NODE,NODE... ...] [--component NODE=MODULE:CLASS]
                  [--remote NODE]... [--discovery localhost|subnet] [--peer HOST]...
                  [--foxglove [PORT]] [--timeout S] [--force] [--no-plots] [--quiet]
                  [--foxglove [PORT]] [--foxglove-rate HZ]
    launch.py compare DIR1 DIR2 [--out DIR]
    launch.py replay DIR/run.mcap [--rate X] [--clock log|sim] [--domain-id N]
    launch.py topics list [-v] [--run DIR | --domain-id N]
    launch.py echo TOPIC [--run DIR | --domain-id N] [--count N] [--history] [--field F] [--full-length]
    launch.py hz TOPIC [--run DIR | --domain-id N] [--window S] [--duration S]
    launch.py param list|get|describe NODE [PARAM] [--run DIR | --domain-id N]
    launch.py node NAME [--domain-id N] [--namespace NS] [--manual] [--ros-args ...]
    launch.py repair DIR/run.mcap [--out FILE]
    launch.py report DIR
    launch.py sweep [--scenario paper1] [--n 200] [--modes fxt exponential] [--out DIR] [--scheduler ADDRESS] ...
    launch.py study FILE.yaml [--out DIR] [--scheduler ADDRESS] ...

A thin command line over the fxts_bringup, fxts_bag and fxts_analysis packages.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

STARTED = time.monotonic()
"""When this command began: ``hz --duration`` and ``echo --timeout`` count from here."""

INTERRUPTED = "launch.py: interrupted before anything started"
"""Ctrl-C while the libraries still load: nothing was started, and a traceback of the import under
way says nothing useful."""

try:
    from fxts_bag.foxglove_bridge import DEFAULT_MAX_HZ, DEFAULT_PORT, BridgeError, parse_port
    from fxts_analysis.helpfmt import DefaultsHelp
    from fxts_bag.inspect_cli import TRUNCATE_LENGTH
    from fxts_ros.graph import GRAPH, SHIPPED
except KeyboardInterrupt:
    print(INTERRUPTED, file=sys.stderr)
    sys.exit(130)


def _bad_inspection_number(args: argparse.Namespace) -> str | None:
    """What is wrong with a number given to topics, echo or hz (None: nothing)."""
    import math  # noqa: PLC0415

    checks = {"topics": [("--wait", getattr(args, "wait", None), "a positive, finite number of seconds")],
              "echo": [("--count", getattr(args, "count", None), "a whole number >= 0 (0: never stop)")],
              "hz": [("--window", getattr(args, "window", None), "a positive, finite number of seconds")]}
    for option, value, want in checks.get(args.command, []):
        if value is None:
            continue
        ok = value >= 0 if option == "--count" else (math.isfinite(value) and value > 0)
        if not ok:
            return f"{option} must be {want}, got {value:g}"
    return None


def _builtin_scenarios() -> str:
    """``paper1, paper2, robust1 or robust2``: the scenario files that are built in."""
    from fxts_analysis.scenarios import builtin_names  # noqa: PLC0415

    names = builtin_names()
    return ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else "".join(names)


def _shared_values() -> str:
    from fxts_analysis.scenarios import SHARED  # noqa: PLC0415

    return ", ".join(SHARED)


def _names(names: tuple[str, ...]) -> str:
    """``a, b and c``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _domain_default() -> int:
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0"))
    except ValueError:
        return 0


def _add_domain(p: argparse.ArgumentParser, *, default: int | None) -> None:
    if default is None:
        p.add_argument("--domain-id", type=int, default=None,
                       help="ROS domain id (default: a free one, printed at start)")
    else:
        p.add_argument("--domain-id", type=int, default=default,
                       help=f"ROS domain id of the graph to join (default: $ROS_DOMAIN_ID or 0, now {default})")


def _add_discovery(p: argparse.ArgumentParser) -> None:
    p.add_argument("--discovery", choices=["localhost", "subnet"], default="localhost",
                   help="how far DDS discovery looks by itself (ROS_AUTOMATIC_DISCOVERY_RANGE); --peer hosts "
                        "are reached either way")
    p.add_argument("--peer", dest="peers", action="append", default=None, metavar="HOST",
                   help="also discover the graph on HOST (ROS_STATIC_PEERS); repeatable (default: none)")


def _add_live_domain(p: argparse.ArgumentParser) -> None:
    """The inspection tools find the run to look at (fxts_bag.live)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--run", type=Path, default=None, metavar="DIR",
                       help="look at the live run writing into DIR (default: the newest live run on this machine)")
    where.add_argument("--domain-id", type=int, default=None,
                       help="look at this ROS domain instead (default: the domain of the run --run names, or of "
                            "the newest live run; with no live run, $ROS_DOMAIN_ID or 0); the tool says on "
                            "stderr which domain it uses and why")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="launch.py", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_parser = sub.add_parser

    def command(name: str, text: str, **kw: object) -> argparse.ArgumentParser:
        # Each sub-command's page opens with what it does and shows every option's default.
        return add_parser(name, help=text, description=text[0].upper() + text[1:] + ".",
                          formatter_class=DefaultsHelp, **kw)


    run = command("run", "run a scenario, record it to DIR/run.mcap, summarise and plot")
    run.add_argument("--scenario", required=True, metavar="NAME|FILE.yaml",
                     help=f"a built-in scenario ({_builtin_scenarios()}) or a ROS 2 parameter-file YAML "
                          "(fxts_launch.base: NAME starts from a built-in one)")
    run.add_argument("--out", required=True, type=Path, help="output directory")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="[NODE.]PARAM=VALUE",
                     help="override a node parameter; without NODE, a value the nodes share "
                          f"({_shared_values()}: set on every node holding it) or a parameter of one node "
                          "only (VALUE parsed as YAML, numbers as written: 1e-4, .5); repeatable")
    run.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    run.add_argument("--mode", choices=["lockstep", "realtime"], default=None,
                     help="lockstep: the plant waits for each command (deterministic); realtime: it follows "
                          "the wall clock (default: the scenario's segway_sim.mode)")
    run.add_argument("--timeout", type=float, default=None,
                     help="wall-clock limit of the run [s] (default 60 + 60 x duration)")
    run.add_argument("--no-plots", action="store_true", help="skip the figures and report.md")
    run.add_argument("--quiet", action="store_true",
                     help="no progress (a bar on a terminal, otherwise a line a second)")
    run.add_argument("--namespace", default="/", metavar="NS",
                     help="put every node and our relative topics under NS (e.g. /robot1); /clock and "
                          "/diagnostics stay global, and two runs on one domain under different namespaces "
                          "record only their own messages")
    run.add_argument("--force", action="store_true",
                     help="replace the files of an earlier run in --out (without it such a directory is refused)")
    run.add_argument("--record-guests", action="store_true",
                     help="also record the topics that only nodes of other namespaces publish (a guest joined with "
                          "launch.py node --namespace); the run's own topics are always recorded")
    comp = run.add_argument_group(
        "composition", f"by default one container process hosts {_names(GRAPH.names)}; they exchange their data "
        "in-process, in the graph's order, and every topic stays visible to outside tools")
    comp.add_argument("--isolated", action="store_true", help="one process per node instead")
    comp.add_argument("--group", dest="groups", action="append", default=[], metavar="NODE,NODE...",
                      type=lambda text: [n.strip() for n in text.split(",") if n.strip()],
                      help="one process hosting these nodes; repeat for each process, naming every node once "
                           "(e.g. --group fxts_recorder,segway_sim,fxts_controller --group fxts_planner)")
    comp.add_argument("--component", dest="components", action="append", default=[], metavar="NODE=MODULE:CLASS",
                      help="host a class of your own in NODE's place (importable by the node's process, e.g. on "
                           f"PYTHONPATH): a fxts_ros.managed.ManagedComponent for {_names(GRAPH.managed)}, "
                           "a fxts_ros.component.Component for the others")
    hosts = run.add_argument_group("across hosts", "the graph on more than one machine (see README)")
    hosts.add_argument("--remote", action="append", default=[], metavar="NODE", choices=list(GRAPH.remote_able),
                       help="NODE runs on another host (launch.py node NODE --manual there): wait for it, "
                            "set its parameters, drive its lifecycle; repeatable")
    _add_discovery(hosts)
    live = run.add_argument_group(
        "live view", "the recorder serves every topic on localhost over the Foxglove WebSocket protocol (ros2msg "
        "schemas, CDR); open it in the Foxglove app with docs/foxglove/fxts_layout.json")
    live.add_argument("--foxglove", nargs="?", const=str(DEFAULT_PORT), default=None, metavar="PORT",
                      help=f"serve the live view on ws://127.0.0.1:PORT (PORT default {DEFAULT_PORT}; 0: a free one; "
                           "printed at start)")
    live.add_argument("--foxglove-rate", type=float, default=DEFAULT_MAX_HZ, metavar="HZ",
                      help="live view: at most HZ messages per topic and second on average, bursts of 16 (0: every "
                           "one; the recording keeps every one)")
    _add_domain(run, default=None)

    cmp_ = command("compare", "overlay runs on shared axes (e.g. FxT vs exponential): p-θ plane, zoom on the deciding "
                   "period, h_i, ‖x(iT) − z_i‖/c per period, u")
    cmp_.add_argument("dirs", nargs="+", type=Path, help="run directories (with run.mcap and summary.json)")
    cmp_.add_argument("--out", type=Path, default=None, help="where compare.png goes (default: the first DIR)")

    rep = command("replay", "republish a recorded MCAP with its timing")
    rep.add_argument("bag", type=Path, help="the MCAP file, or a run directory (its run.mcap)")
    rep.add_argument("--rate", type=float, default=1.0, help="time scale (2: twice as fast; 0: no waiting)")
    rep.add_argument("--clock", choices=["log", "sim"], default="log",
                     help="pace by the recorded receive (wall-clock) time, the default, or by the recorded "
                          "/clock (simulated time: --rate 1 replays a lockstep run at real-time speed)")
    rep.add_argument("--topics", nargs="*", default=None, help="only these topics")
    rep.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                     help="before starting, wait until every replayed topic has N subscribers")
    rep.add_argument("--wait-timeout", type=float, default=30.0,
                     help="how long --wait-subscribers waits before giving up [s]")
    _add_domain(rep, default=_domain_default())

    top = command("topics", "list the topics of a running graph")
    top.add_argument("action", choices=["list"], help="what to do (list: names and types, -v: endpoints)")
    top.add_argument("-v", "--verbose", action="store_true", help="publishers, subscribers and QoS")
    top.add_argument("--wait", type=float, default=10.0,
                     help="longest wait for discovery to settle [s]: the list is printed once the graph has not "
                          "changed for 0.75 s and every endpoint's node is named (at least 1 s after joining)")
    _add_live_domain(top)

    echo = command("echo", "print a topic's messages as YAML")
    echo.add_argument("topic", help="the topic's name, e.g. /segway/state")
    echo.add_argument("--count", type=int, default=0, help="stop after N messages (0: never)")
    echo.add_argument("--timeout", type=float, default=0.0,
                      help="give up after S seconds, waiting for a publisher included (0: never)")
    echo.add_argument("--history", action="store_true",
                      help="first print what TRANSIENT_LOCAL publishers have stored from before echo joined, "
                           "oldest first; with --count N only the newest N of it (--count 1: the newest stored "
                           "message) (default: live messages only, as ros2 topic echo)")
    echo.add_argument("--field", default=None, metavar="FIELD",
                      help="print only this field of each message, e.g. z_target or header.stamp "
                           "(default: the whole message)")
    echo.add_argument("-l", "--truncate-length", type=int, default=TRUNCATE_LENGTH, metavar="N",
                      help="show at most N items of an array (and N characters of a string), then '...'")
    echo.add_argument("-f", "--full-length", action="store_true",
                      help="show arrays and strings whole (default: shortened to --truncate-length)")
    _add_live_domain(echo)

    hz = command("hz", "print a topic's message rate once a second")
    hz.add_argument("topic", help="the topic's name, e.g. /segway/voltage")
    hz.add_argument("--window", type=float, default=1.0, help="averaging window [s]")
    hz.add_argument("--duration", type=float, default=0.0,
                    help="stop S seconds after the command started, start-up and the wait for a publisher "
                         "included (0: never)")
    _add_live_domain(hz)

    par = command("param", "list, get or describe a live node's parameters (its ROS 2 parameter services, as "
                  "ros2 param does)")
    par.add_argument("action", choices=["list", "get", "describe"],
                     help="list: the node's parameter names; get: one value; describe: its type, description "
                          "and constraints (read at configure, ranges)")
    par.add_argument("node", metavar="NODE",
                     help="the node, e.g. fxts_controller (under the run's namespace) or /robot1/fxts_controller")
    par.add_argument("param", nargs="?", default=None, metavar="PARAM", help="the parameter (get, describe)")
    par.add_argument("--timeout", type=float, default=10.0,
                     help="how long to wait for the node and its answers [s]")
    _add_live_domain(par)

    one = command("node", "start one node on its own, joining a running graph (remap it with --ros-args)")
    one.add_argument("name", metavar="NAME", choices=list(SHIPPED.names), help=_names(SHIPPED.names))
    one.add_argument("--namespace", default="/", metavar="NS", help="the node's namespace (its relative topics follow)")
    one.add_argument("--manual", action="store_true",
                     help="leave a managed node unconfigured for a lifecycle manager (default: it configures "
                          "and activates itself)")
    _add_discovery(one)
    _add_domain(one, default=_domain_default())
    one.usage = "launch.py node NAME [--domain-id N] [--namespace NS] [--manual] [--discovery ...] [--peer HOST]... " \
                "[--ros-args ARG...]"
    one.epilog = ("Everything after --ros-args goes to the node as is: -r FROM:=TO remaps a topic, "
                  "-p NAME:=VALUE sets a parameter, --params-file FILE reads a parameter file.")

    rpt = command("report", "make the figures and report.md of a run directory again (a run that was interrupted, "
                  "repaired or run with --no-plots), from its run.mcap, params.yaml and summary.json")
    rpt.add_argument("dir", type=Path, metavar="DIR", help="the run's directory (run --out DIR)")

    fix = command("repair", "rebuild a valid MCAP from a truncated one (recorder or launcher killed)")
    fix.add_argument("bag", type=Path, help="the MCAP file, or a run directory (its run.mcap)")
    fix.add_argument("--out", type=Path, default=None,
                     help="write the repaired MCAP here (default: in place, original kept as BAG.damaged)")
    # Everything after "sweep" or "study" is that module's own command line (launch.py sweep --help).
    add_parser("sweep", add_help=False,
               help="periodic safety over a seeded sample of X_T, on a local or a running Dask cluster "
                    "(sweep.json, sweep.png)")
    add_parser("study", add_help=False,
               help="parameter sets (a list or a grid) x cases from a YAML file: a table (CSV, Markdown) and plots")
    return ap


def _bag(path: Path) -> Path:
    """A run directory stands for its ``run.mcap``."""
    return path / "run.mcap" if path.is_dir() else path


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    # ``--ros-args ...`` belongs to the node (launch.py node): everything after it is passed on.
    ros_args = argv[argv.index("--ros-args") + 1:] if "--ros-args" in argv else []
    argv = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    args, rest = ap.parse_known_args(argv)
    if ros_args and args.command != "node":
        ap.error("--ros-args is for launch.py node (run takes --set NODE.PARAM=VALUE)")
    if args.command == "sweep":
        from fxts_analysis.sweep import main as sweep_main

        return sweep_main(rest, prog="launch.py sweep")
    if args.command == "study":
        from fxts_analysis.study import main as study_main

        return study_main(rest, prog="launch.py study")
    if rest:
        ap.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.command != "run" and getattr(args, "domain_id", None) is not None:  # run checks its own
        from fxts_ros.domain import check_domain_id

        try:
            check_domain_id(args.domain_id)
        except ValueError as exc:
            print(f"launch.py: {exc}", file=sys.stderr)
            return 2
    if args.command == "run":
        from fxts_bringup.launcher import Options, run

        components = {}
        for item in args.components:
            role, sep, target = item.partition("=")
            if not sep or ":" not in target:
                ap.error(f"--component takes NODE=MODULE:CLASS, got {item!r}")
            components[role] = target
        try:
            foxglove = None if args.foxglove is None else parse_port(args.foxglove)
        except BridgeError as exc:
            print(f"launch.py: {exc}", file=sys.stderr)
            return 2
        return run(Options(scenario=args.scenario, out=args.out, overrides=args.overrides,
                           duration_s=args.duration, mode=args.mode, domain_id=args.domain_id,
                           timeout_s=args.timeout, plots=not args.no_plots, quiet=args.quiet,
                           isolated=args.isolated, groups=args.groups, components=components,
                           force=args.force, namespace=args.namespace, remote=args.remote,
                           discovery=args.discovery, peers=args.peers or [], foxglove=foxglove,
                           foxglove_max_hz=args.foxglove_rate, record_guests=args.record_guests))
    if args.command == "compare":
        from fxts_analysis.plots import compare

        missing = [d for d in args.dirs if not (d / "summary.json").is_file()]
        if missing:
            print(f"launch.py: no summary.json in {', '.join(map(str, missing))}", file=sys.stderr)
            return 2
        path = compare(args.dirs, args.out or args.dirs[0])
        print(f"[launch] comparison: {path}")
        return 0
    if args.command == "node":
        from fxts_bringup.single_node import main as node_main

        return node_main(args.name, domain_id=args.domain_id, namespace=args.namespace, manual=args.manual,
                         ros_args=ros_args, discovery=args.discovery, peers=args.peers or ())
    if args.command == "report":
        from fxts_bringup.run_outputs import remake_report

        return remake_report(args.dir)
    if args.command == "repair":
        from fxts_bag.repair import main as repair_main
        from fxts_bringup.run_outputs import summary_after_repair

        code = repair_main(_bag(args.bag), out=args.out)
        if code == 0:
            summary_after_repair(args.out or _bag(args.bag))
        return code
    from fxts_bag import inspect_cli, replay

    if args.command == "replay":
        return replay.main(_bag(args.bag), rate=args.rate, domain_id=args.domain_id, topics=args.topics,
                           wait_subscribers=args.wait_subscribers, wait_timeout_s=args.wait_timeout,
                           clock=args.clock)
    from fxts_bag.live import NoLiveRun, resolve_run

    bad = _bad_inspection_number(args)
    if bad is not None:
        print(f"launch.py {args.command}: {bad}", file=sys.stderr)
        return 2
    if args.command == "echo" and args.truncate_length < 1:
        print(f"launch.py echo: --truncate-length must be >= 1, got {args.truncate_length}", file=sys.stderr)
        return 2
    try:
        domain_id, why, namespace = resolve_run(args.domain_id, args.run)
    except NoLiveRun as exc:
        print(f"launch.py: {exc}", file=sys.stderr)
        return 2
    print(f"[{args.command}] ROS domain {domain_id}: {why}", file=sys.stderr, flush=True)
    if args.command == "topics":
        from fxts_bag.live import live_recorder

        return inspect_cli.topics_list(domain_id=domain_id, verbose=args.verbose, wait_s=args.wait,
                                       expect=live_recorder(domain_id, namespace))
    if args.command == "echo":
        return inspect_cli.echo(args.topic, domain_id=domain_id, count=args.count, timeout_s=args.timeout,
                                history=args.history, field=args.field, full_length=args.full_length,
                                truncate_length=args.truncate_length, started=STARTED)
    if args.command == "param":
        from fxts_bag import param_cli  # noqa: PLC0415

        return param_cli.main(args.action, args.node, args.param, domain_id=domain_id, namespace=namespace,
                              timeout_s=args.timeout)
    return inspect_cli.hz(args.topic, domain_id=domain_id, window_s=args.window, duration_s=args.duration,
                          started=STARTED)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:
        # The reader of our output went away (``| head``): stop quietly, as a shell tool does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(141)
    except KeyboardInterrupt:  # before a command installed its own handling
        print(INTERRUPTED, file=sys.stderr)
        sys.exit(130)
