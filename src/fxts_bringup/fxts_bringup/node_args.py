"""``launch.py node NAME --ros-args ...``: the parameters given there checked as ``run --set`` checks
them, and what the node will wait for once it runs, said before it starts.

A ROS node ignores an override of a parameter it does not declare, so ``-p mdoe:=fxt`` would
start the controller in its default mode without a word; here it is one line with exit 2 naming
the nearest parameter. Values are checked against the node's table (a number where a number is
declared, in any written form, finite). ``--params-file`` sections for the node are checked the
same way.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fxts_ros.graph import SHIPPED

__all__ = ["check_parameters", "node_table", "waits_for"]

ROS_OWN = ("use_sim_time", "start_type_description_service")
"""Parameters every rclpy node declares itself."""


def node_table(name: str) -> dict[str, Any]:
    """``{parameter: default}`` of node ``name`` (its own table, plus what every managed node has)."""
    role = SHIPPED[name]
    # The parameter table of the role, or the one next to its component (the recorder's).
    module = importlib.import_module(role.parameters or role.component.partition(":")[0])
    table = {p.name: p.default for p in module.PARAMS}
    if role.managed:
        table["autostart"] = False
    return {**table, **dict.fromkeys(ROS_OWN, False)}


def _overrides(ros_args: Sequence[str]) -> list[tuple[str, str, str]]:
    """``[(where, parameter, raw value)]`` of every ``-p``/``--param`` in ``ros_args``."""
    out = []
    args = list(ros_args)
    for i, arg in enumerate(args):
        if arg in ("-p", "--param") and i + 1 < len(args):
            text = args[i + 1]
        elif arg.startswith("--param="):
            text = arg.split("=", 1)[1]
        else:
            continue
        name, sep, raw = text.partition(":=")
        if not sep:
            msg = f"-p {text!r}: expected NAME:=VALUE, e.g. -p mode:=exponential"
            raise ValueError(msg)
        out.append((f"-p {text}", name, raw))
    return out


def _file_params(ros_args: Sequence[str], node: str, namespace: str) -> list[tuple[str, str, Any]]:
    """``[(where, parameter, value)]`` of the sections of every ``--params-file`` meant for ``node``."""
    from fxts_analysis.yamlfile import read_yaml  # noqa: PLC0415

    full = f"{namespace.rstrip('/')}/{node}"
    out = []
    args = list(ros_args)
    for i, arg in enumerate(args):
        if arg != "--params-file" or i + 1 >= len(args):
            continue
        path = Path(args[i + 1])
        doc = read_yaml(path, "parameter", ValueError)
        if not isinstance(doc, dict):
            msg = f"--params-file {path}: a ROS 2 parameter file maps node names to {{ros__parameters: ...}}"
            raise ValueError(msg)
        for section, body in doc.items():
            if str(section).strip("/") not in (node, full.strip("/"), "**"):
                continue
            params = body.get("ros__parameters") if isinstance(body, dict) else None
            if not isinstance(params, dict):
                continue
            out += [(f"--params-file {path} ({section})", k, v) for k, v in params.items()]
    return out


def check_parameters(node: str, ros_args: Sequence[str], namespace: str = "/") -> dict[str, Any]:
    """The parameters ``ros_args`` give ``node`` (checked, typed, and with the node's own settings
    check on the values it will run with); ValueError with one line for an unknown one (naming the
    nearest), a value of the wrong kind or one the node would refuse."""
    from fxts_analysis.scenarios import ScenarioError, check_node, coerce, nearest  # noqa: PLC0415
    from fxts_ros.numbers import load_yaml  # noqa: PLC0415

    table = node_table(node)
    given: dict[str, Any] = {}
    items: list[tuple[str, str, Any]] = []
    for where, name, raw in _overrides(ros_args):
        items.append((where, name, load_yaml(raw) if raw.strip() else raw))
    items = _file_params(ros_args, node, namespace) + items  # -p wins over a file, as in rcl
    for where, name, value in items:
        target, colon, param = name.rpartition(":")
        if colon:  # -p node_name:param:=value is for that node only
            if target.strip("/").rsplit("/", 1)[-1] != node:
                continue
            name = param
        if name not in table:
            known = ", ".join(sorted(n for n in table if n not in ROS_OWN))
            msg = f"unknown parameter {node}.{name} in {where}{nearest(name, table)} (known: {known})"
            raise ValueError(msg)
        default = table[name]
        try:
            given[name] = value if default is None else coerce(node, name, value, default)
        except ScenarioError as exc:
            raise ValueError(f"{exc} ({where})") from None
    try:
        check_node(node, {**table, **given})
    except ScenarioError as exc:
        raise ValueError(str(exc)) from None
    return given


def waits_for(node: str, given: dict[str, Any], *, manual: bool, namespace: str = "/") -> str:
    """What ``node`` does once started, before it sends anything: a sentence for the user."""
    full = f"{namespace.rstrip('/')}/{node}"
    if node == "fxts_recorder":
        return "records from its start; Ctrl-C stops it"
    if not SHIPPED[node].managed:
        return "answers what it reads from its start, once its readers are there; Ctrl-C stops it"
    if manual:
        return (f"waits unconfigured for a lifecycle manager (e.g. `ros2 lifecycle set {full} configure`, then "
                f"`activate`; or a run's --remote {node}); Ctrl-C stops it")
    values = {**node_table(node), **given}
    timeout = values.get("start_timeout_s")
    bound = f" (up to {timeout:g} s)" if isinstance(timeout, (int, float)) else ""
    if node == "segway_sim":
        readers = list(values.get("expected_readers") or ())
        count = int(values.get("expected_subscribers") or 0)
        gate = (f"{count} subscriber(s) of segway/state" if count else "") + (
            f"{' among them ' if count else ''}{', '.join(readers)}" if readers else "")
        then = ("then steps, waiting in lockstep for each state's command" if values.get("mode", "lockstep") == "lockstep"
                else "then steps with the wall clock")
    elif node == "fxts_controller":
        voltage, status = (list(values.get("expected_subscribers") or [0, 0]) + [0, 0])[:2]
        parts = [f"{voltage} subscriber(s) of segway/voltage" if voltage else "",
                 f"{status} of fxts/controller_status" if status else ""]
        gate = " and ".join(p for p in parts if p)
        then = ("then answers each state on segway/state, on a period boundary once that period's plan has come on "
                "fxts/reference" if values.get("lockstep", True)
                else "then answers the newest state on segway/state with the newest plan")
    else:
        count = int(values.get("expected_subscribers") or 0)
        gate = f"{count} subscriber(s) of fxts/reference" if count else ""
        then = "then plans from the plant's state at each planning instant (segway/boundary_state)"
    start = f"its start gate waits for {gate}{bound}, " if gate else "its start gate waits for no reader, "
    return f"configures and activates itself; {start}{then}; Ctrl-C stops it"
