"""``launch.py node NAME``: one fxts node on its own, joining a graph that is already there.

It runs the node's entry point in this process's place (``exec``: Ctrl-C and the exit code are
the node's own) on the given domain, under the given namespace, with ``--ros-args`` passed
through, so the node can be remapped onto another robot's topics::

    launch.py node fxts_controller --domain-id 7 --ros-args \\
        -r segway/state:=/other/odom -r segway/voltage:=/other/cmd -p lockstep:=false

A managed node configures and activates itself (``-p autostart:=true``), as a node that joins a
graph without a lifecycle manager must; ``--manual`` leaves it unconfigured for one (``ros2
lifecycle set``, nav2's lifecycle manager). Discovery stays on this machine unless asked
otherwise (:mod:`fxts_ros.domain`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from fxts_bringup.node_args import check_parameters, waits_for
from fxts_ros.domain import discovery_env
from fxts_ros.graph import SHIPPED
from fxts_ros.workspace import ament_env, node_executable

__all__ = ["main"]


def command(name: str, *, namespace: str = "/", manual: bool = False, ros_args: Sequence[str] = ()) -> list[str]:
    """The node's command line (raises ValueError for an unknown node)."""
    if name not in SHIPPED:
        msg = f"unknown node {name!r}: choose from {', '.join(SHIPPED.names)}"
        raise ValueError(msg)
    role = SHIPPED[name]
    if role.package and role.executable:
        argv = [str(node_executable(role.package, role.executable)), "--ros-args"]
    else:
        argv = [str(node_executable("fxts_bringup", "fxts_container")), f"{name}={role.component}", "--ros-args"]
    if namespace != "/":
        argv += ["-r", f"__ns:={namespace}"]
    if role.managed and not manual:
        argv += ["-p", "autostart:=true"]
    return [*argv, *(a for a in ros_args if a != "--ros-args")]


def main(name: str, *, domain_id: int, namespace: str = "/", manual: bool = False,
         ros_args: Sequence[str] = (), discovery: str = "localhost", peers: Sequence[str] = ()) -> int:
    """Validate, say what runs where, and become the node. Returns 2 for invalid input."""
    from fxts_bringup.run_options import check_namespace  # noqa: PLC0415

    try:
        if not 0 <= domain_id <= 232:
            msg = f"--domain-id must be in 0..232, got {domain_id}"
            raise ValueError(msg)
        check_namespace(namespace)
        argv = command(name, namespace=namespace, manual=manual, ros_args=ros_args)
        # A node ignores an override it does not declare: refuse a misspelt one here, as run --set does.
        waits = waits_for(name, check_parameters(name, ros_args, namespace), manual=manual, namespace=namespace)
        env = discovery_env(domain_id, ament_env(), discovery=discovery, peers=peers)
    except (ValueError, FileNotFoundError) as exc:
        print(f"launch.py node: {exc}", file=sys.stderr)
        return 2
    where = f"namespace {namespace}, " if namespace != "/" else ""
    print(f"[launch] {name} on ROS domain {domain_id} ({where}discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE'].lower()}"
          f"{', peers ' + env['ROS_STATIC_PEERS'] if env.get('ROS_STATIC_PEERS') else ''}); {waits}", flush=True)
    env["PYTHONUNBUFFERED"] = "1"
    os.execve(argv[0], argv, env)
    return 0  # not reached
