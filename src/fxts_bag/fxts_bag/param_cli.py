"""``launch.py param list|get|describe NODE [PARAM]``: a live node's parameters, without a ``ros2`` CLI.

The wheels have no ``ros2 param``; this asks the node's standard parameter services
(``rcl_interfaces/srv/ListParameters``, ``GetParameters``, ``DescribeParameters``, which every
rclpy node serves under ``<node>/list_parameters`` and so on) and prints what ``ros2 param``
prints. Our nodes answer them from their container's loop (within about 0.1 s).
"""

from __future__ import annotations

import difflib
import sys
import time
from typing import Any

from fxts_bag.rosenv import Stop, use_domain

__all__ = ["describe_text", "main", "node_name", "value_text"]

ACTIONS = ("list", "get", "describe")
_TYPE_NAMES = {1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array", 6: "boolean array",
               7: "integer array", 8: "double array", 9: "string array"}
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                 5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
                 8: "double_array_value", 9: "string_array_value"}


class ParamError(Exception):
    """One line for the user; ``code`` the exit code (2: invalid input, 1: nothing answered)."""

    def __init__(self, text: str, code: int) -> None:
        super().__init__(text)
        self.code = code


def node_name(name: str, namespace: str = "/") -> str:
    """The fully qualified node name: ``fxts_controller`` under ``namespace``, or ``name`` itself
    when it starts with ``/``."""
    if name.startswith("/"):
        return name.rstrip("/") or "/"
    return f"{namespace.rstrip('/')}/{name}"


def value_text(value: Any) -> str:
    """A ``rcl_interfaces/msg/ParameterValue`` as ``ros2 param get`` words it."""
    kind = int(value.type)
    if kind == 0:
        return "Parameter not set."
    raw = getattr(value, _VALUE_FIELDS[kind])
    if hasattr(raw, "tolist"):
        raw = raw.tolist()
    if isinstance(raw, (list, tuple)):
        raw = list(raw)
    label = _TYPE_NAMES[kind]
    return f"{label[0].upper()}{label[1:]} value is: {raw}"


def describe_text(d: Any) -> str:
    """A ``rcl_interfaces/msg/ParameterDescriptor`` as ``ros2 param describe`` shows it."""
    lines = [f"Parameter name: {d.name}", f"  Type: {_TYPE_NAMES.get(int(d.type), 'not set')}"]
    if d.description:
        lines.append(f"  Description: {d.description}")
    constraints = []
    if d.read_only:
        constraints.append("    Read only: true")
    if d.additional_constraints:
        constraints.append(f"    Additional constraints: {d.additional_constraints}")
    for r in d.floating_point_range:
        constraints += [f"    Min value: {r.from_value:g}", f"    Max value: {r.to_value:g}"]
        if r.step:
            constraints.append(f"    Step: {r.step:g}")
    for r in d.integer_range:
        constraints += [f"    Min value: {r.from_value}", f"    Max value: {r.to_value}"]
        if r.step:
            constraints.append(f"    Step: {r.step}")
    if constraints:
        lines += ["  Constraints:", *constraints]
    return "\n".join(lines)


def _nodes(node: Any) -> list[str]:
    return sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()
                  if not n.startswith("fxts_param"))


def _call(node: Any, client: Any, request: Any, stop: Stop, timeout_s: float) -> Any:
    import rclpy  # noqa: PLC0415

    future = client.call_async(request)
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if stop.requested or time.monotonic() > deadline:
            return None
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.result()


def _find(node: Any, target: str, stop: Stop, timeout_s: float, domain_id: int) -> None:
    """Wait until ``target`` is discovered; ParamError naming the nodes there are when it is not."""
    start = time.monotonic()
    said = False
    while not stop.requested:
        names = _nodes(node)
        if target in names:
            return
        now = time.monotonic()
        if now - start > timeout_s:
            close = difflib.get_close_matches(target, names, n=1, cutoff=0.6)
            near = f" (did you mean {close[0]}?)" if close else ""
            there = f"; the nodes there: {', '.join(names)}" if names else "; no node was discovered there"
            msg = f"no node {target} on ROS domain {domain_id} within {timeout_s:g} s{near}{there}"
            raise ParamError(msg, 1)
        if not said and now - start > 2.0:
            print(f"[param] waiting for {target} on domain {domain_id} (up to {timeout_s:g} s) ...",
                  file=sys.stderr, flush=True)
            said = True
        time.sleep(0.05)


def _names(node: Any, target: str, stop: Stop, timeout_s: float) -> list[str]:
    from rcl_interfaces.srv import ListParameters  # noqa: PLC0415

    client = node.create_client(ListParameters, f"{target}/list_parameters")
    if not client.wait_for_service(timeout_sec=timeout_s):
        msg = f"{target} serves no parameters (no {target}/list_parameters within {timeout_s:g} s)"
        raise ParamError(msg, 1)
    answer = _call(node, client, ListParameters.Request(), stop, timeout_s)
    if answer is None:
        msg = f"{target} did not answer list_parameters within {timeout_s:g} s"
        raise ParamError(msg, 1)
    return sorted(answer.result.names)


def _known(names: list[str], param: str, target: str) -> None:
    if param not in names:
        close = difflib.get_close_matches(param, names, n=1, cutoff=0.6)
        near = f" (did you mean {close[0]!r}?)" if close else ""
        msg = f"{target} has no parameter {param!r}{near}; `launch.py param list {target}` lists them"
        raise ParamError(msg, 2)


def run(action: str, target: str, param: str | None, *, domain_id: int, timeout_s: float) -> int:
    """Do ``action`` on node ``target`` (fully qualified) on ``domain_id``; the exit code."""
    from rcl_interfaces.srv import DescribeParameters, GetParameters  # noqa: PLC0415

    use_domain(domain_id)
    import rclpy  # noqa: PLC0415 - after the domain is set
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    stop = Stop()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fxts_param", enable_rosout=False, start_parameter_services=False)
    try:
        _find(node, target, stop, timeout_s, domain_id)
        names = _names(node, target, stop, timeout_s)
        if action == "list":
            print(f"{target}:")
            for name in names:
                print(f"  {name}")
            return 0
        assert param is not None
        _known(names, param, target)
        if action == "get":
            client = node.create_client(GetParameters, f"{target}/get_parameters")
            answer = client.wait_for_service(timeout_sec=timeout_s) and _call(
                node, client, GetParameters.Request(names=[param]), stop, timeout_s)
            if not answer:
                raise ParamError(f"{target} did not answer get_parameters within {timeout_s:g} s", 1)
            print(value_text(answer.values[0]))
            return 0
        client = node.create_client(DescribeParameters, f"{target}/describe_parameters")
        answer = client.wait_for_service(timeout_sec=timeout_s) and _call(
            node, client, DescribeParameters.Request(names=[param]), stop, timeout_s)
        if not answer:
            raise ParamError(f"{target} did not answer describe_parameters within {timeout_s:g} s", 1)
        print(describe_text(answer.descriptors[0]))
        return 0
    except ParamError as exc:
        if stop.requested:
            return 130
        print(f"launch.py param: {exc}", file=sys.stderr)
        return exc.code
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(action: str, name: str, param: str | None, *, domain_id: int, namespace: str = "/",
         timeout_s: float = 10.0) -> int:
    """``launch.py param ACTION NODE [PARAM]``: checks the arguments, then :func:`run`."""
    if action not in ACTIONS:
        print(f"launch.py param: the actions are {', '.join(ACTIONS)}, got {action!r}", file=sys.stderr)
        return 2
    if action == "list" and param is not None:
        print(f"launch.py param: list takes a node only (got also {param!r}); get and describe take a "
              "parameter", file=sys.stderr)
        return 2
    if action != "list" and param is None:
        print(f"launch.py param: {action} needs a parameter: launch.py param {action} NODE PARAM", file=sys.stderr)
        return 2
    return run(action, node_name(name, namespace), param, domain_id=domain_id, timeout_s=timeout_s)
