"""The run's managed nodes through their lifecycle: brought up at the start, remote ones released
at the end (:mod:`fxts_bringup.lifecycle_manager` is the client of their services)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from fxts_bringup.run_outputs import say

if TYPE_CHECKING:
    from fxts_bringup.run_plan import Plan, Processes
    from fxts_ros.stop import StopSignals

__all__ = ["NODES_READY_TIMEOUT_S", "RunFailed", "bring_up", "release_remote"]

NODES_READY_TIMEOUT_S = 90.0
"""How long the managed nodes have to offer their lifecycle services (process start-up)."""


class RunFailed(RuntimeError):
    """The run itself failed (a node died, a timeout); the message is one line for the user."""


def bring_up(procs: Processes, plan: Plan, *, env: dict[str, str], stop: StopSignals) -> None:
    """Take the managed nodes to active through their lifecycle services; a remote node first gets
    the scenario's parameters. Raises RunFailed. With remote nodes the manager stays (in
    ``procs.manager``) to release them at the end."""
    from fxts_bringup.lifecycle_manager import LifecycleError, LifecycleManager  # noqa: PLC0415

    def alive() -> str | None:
        if stop.requested:
            return "interrupted (SIGINT/SIGTERM) while the nodes were starting"
        for name, child in procs.processes.items():
            if child.returncode is not None:
                return (f"{name} exited with code {child.returncode} while starting "
                        f"(see {child.log_path}): {child.tail(1)}")
        return None

    t0 = time.monotonic()
    managed = plan.graph.managed
    manager = LifecycleManager(int(env["ROS_DOMAIN_ID"]), namespace=plan.namespace, env=env, graph=plan.graph)
    try:
        try:
            manager.wait_for(managed, timeout_s=NODES_READY_TIMEOUT_S, alive=alive)
        except LifecycleError as exc:
            if plan.remote:
                raise LifecycleError(f"{exc} (a --remote node is started on its host with "
                                     "launch.py node NAME --manual, on this domain and with --peer)") from None
            raise
        for node in plan.remote:
            state = manager.state(node)
            if state != "unconfigured":
                msg = (f"{node} on the other host is {state}: the run configures it itself "
                       f"(start it with launch.py node {node} --manual, or clean it up)")
                raise LifecycleError(msg)
            problems = manager.set_parameters(node, plan.scenario.params[node])
            if problems:
                raise LifecycleError(f"{node} refused the scenario's parameters: {problems[0]}")
        refused = manager.bring_up(managed)
        if refused:
            node, transition = refused[0]
            if node in plan.remote:
                msg = f"{node} (on another host) refused to {transition}: see its own output"
            else:
                child = procs.of(node)
                msg = f"{node} refused to {transition} (see {child.log_path}): {child.tail(1)}"
            raise LifecycleError(msg)
    except LifecycleError as exc:
        _back_to_unconfigured(manager, plan.remote)
        manager.close()
        raise RunFailed(str(exc)) from None
    say(f"{', '.join(managed)} configured and active (lifecycle bring-up {time.monotonic() - t0:.2f} s)")
    if plan.remote:
        procs.manager = manager
    else:
        manager.close()


def _back_to_unconfigured(manager: Any, nodes: tuple[str, ...]) -> None:
    """After a failed bring-up: the nodes on other hosts back to unconfigured, ready for the next
    run (each as far as it got; one that is unreachable stays as it is)."""
    from fxts_bringup.lifecycle_manager import LifecycleError  # noqa: PLC0415

    for node in nodes:
        try:
            manager.bring_down([node])
        except LifecycleError:
            continue


def release_remote(procs: Processes, plan: Plan) -> str | None:
    """Deactivate the remote nodes (their diagnostics then give their final counts) and clean them
    up for the next run. Returns a problem, or None."""
    manager = procs.manager
    if manager is None:
        return None
    from fxts_bringup.lifecycle_manager import LifecycleError  # noqa: PLC0415

    procs.manager = None
    try:
        refused = manager.bring_down(plan.remote)
        if refused:
            return "; ".join(f"{node} refused to {transition} at the end of the run" for node, transition in refused)
        return None
    except LifecycleError as exc:
        return str(exc)
    finally:
        manager.close()
