"""The managed nodes' lifecycle, driven from an outside client through the standard services.

The controller runs alone in its own process (its entry point, no ``autostart``); the test is
another process's client on the same domain: ``<node>/get_state``, ``<node>/change_state`` and
``<node>/set_parameters``, as ``ros2 lifecycle`` and ``ros2 param`` use them. A second test
checks what the plant does when its commands stop (realtime: 0 V after ``command_hold_s``).
"""

from __future__ import annotations

import time

import pytest
from fxts_msgs.msg import SegwayState, VoltageCommand
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from fxts_bringup.lifecycle_manager import LifecycleManager
from fxts_ros import qos, topics
from fxts_ros.workspace import node_executable


@pytest.fixture
def manager(ros_env: dict[str, str]):  # noqa: ANN201
    m = LifecycleManager(int(ros_env["ROS_DOMAIN_ID"]), env=ros_env)
    yield m
    m.close()


def _set(m: LifecycleManager, node: str, name: str, value: object) -> tuple[bool, str]:
    cli = m.node.create_client(SetParameters, f"/{node}/set_parameters")
    assert cli.wait_for_service(timeout_sec=20.0)
    future = cli.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    assert m.spin_until(future.done, 10.0), "set_parameters did not answer"
    result = future.result().results[0]
    return result.successful, result.reason


def _timed_change(m: LifecycleManager, node: str, transition: str) -> tuple[bool, float]:
    t0 = time.monotonic()
    refused = m.change([node], transition)
    return not refused, time.monotonic() - t0


def test_an_outside_client_takes_the_controller_through_its_lifecycle(processes, manager) -> None:
    ctl = processes.start(node_executable("fxts_controller"), "--ros-args", "-p", "lockstep:=false")
    manager.wait_for(["fxts_controller"], timeout_s=30.0, alive=lambda: None if ctl.poll() is None else "exited")
    m = manager
    logs: list[str] = []
    m.node.create_subscription(Log, "/rosout", lambda msg: logs.append(msg.msg), 100)
    cmds: list[VoltageCommand] = []
    m.node.create_subscription(VoltageCommand, topics.VOLTAGE, cmds.append, qos.STREAM_SUB)
    states = m.node.create_publisher(SegwayState, topics.STATE, qos.STREAM)
    answer_s: list[float] = []

    def change(transition: str) -> bool:
        ok, took = _timed_change(m, "fxts_controller", transition)
        answer_s.append(took)
        return ok

    assert m.state("fxts_controller") == "unconfigured"
    assert not change("activate")  # not from unconfigured: refused by the state machine
    assert m.state("fxts_controller") == "unconfigured"

    # Unconfigured: configure-time parameters may change; configure checks them together.
    assert _set(m, "fxts_controller", "d", 0.001) == (True, "")  # below c: invalid, found at configure
    assert not change("configure")
    assert m.state("fxts_controller") == "unconfigured"
    assert m.spin_until(lambda: any("configure refused" in line and "d" in line for line in logs), 10.0), logs
    assert _set(m, "fxts_controller", "d", 0.6) == (True, "")
    assert change("configure")
    assert m.state("fxts_controller") == "inactive"

    ok, reason = _set(m, "fxts_controller", "c", 0.7)
    assert not ok and "unconfigured" in reason and "inactive" in reason, reason

    # Inactive: a state gets no answer (the newest one is held, and answered at activation).
    def state(step: int) -> None:
        s = SegwayState(step=step, p=0.01, theta=0.01, lockstep=False)
        s.header.stamp.sec, s.header.stamp.nanosec = 0, 100_000 * step + 1
        states.publish(s)

    m.spin_until(lambda: states.get_subscription_count() > 0, 10.0)
    state(1)
    assert not m.spin_until(lambda: bool(cmds), 0.5)

    assert change("activate")
    assert m.state("fxts_controller") == "active"
    assert m.spin_until(lambda: bool(cmds), 10.0) and [c.step for c in cmds] == [1]  # the held state
    ok, reason = _set(m, "fxts_controller", "c", 0.7)
    assert not ok and "active" in reason and "configured" in reason, reason
    assert _set(m, "fxts_controller", "w_delta", -1.0)[0] is False  # live, validated
    assert _set(m, "fxts_controller", "mode", "exponential") == (True, "")  # live, accepted
    state(2)
    assert m.spin_until(lambda: len(cmds) > 1, 10.0), "the active controller did not answer"
    assert cmds[-1].step == 2 and cmds[-1].u == 0.0  # no plan yet: u = 0 (QP_NO_REFERENCE)

    assert change("deactivate")
    n = len(cmds)
    state(3)
    assert not m.spin_until(lambda: len(cmds) > n, 0.5)  # inactive: publishes nothing
    assert change("cleanup")
    assert m.state("fxts_controller") == "unconfigured"
    refused = m.change(["fxts_controller"], "deactivate")
    assert refused == ["fxts_controller"]
    assert max(answer_s) < 5.0, answer_s  # none waits for a peer (typically ~0.1 s: the service period)
    print(f"transition answer times [s]: {[round(t, 3) for t in answer_s]}")
    ctl.terminate()
    assert ctl.wait(timeout=20) in (0, -2, -15)


def test_realtime_plant_applies_zero_volts_once_commands_stop(processes, manager) -> None:
    plant = processes.start(node_executable("segway_sim"), "--ros-args", "-p", "autostart:=true",
                            "-p", "mode:=realtime", "-p", "dt:=0.001", "-p", "duration_s:=1.0",
                            "-p", "command_hold_s:=0.05", "-p", "expected_subscribers:=1")
    m = manager
    got: list[SegwayState] = []
    m.node.create_subscription(SegwayState, topics.STATE, got.append, qos.STREAM_SUB)
    commands = m.node.create_publisher(VoltageCommand, topics.VOLTAGE, qos.STREAM)
    assert m.spin_until(lambda: len(got) > 50, 60.0), "no states"
    m.spin_until(lambda: commands.get_subscription_count() > 0, 10.0)
    commands.publish(VoltageCommand(step=got[-1].step, u=99.0))  # saturated to u_max = 25
    assert m.spin_until(lambda: any(s.u_applied != 0.0 for s in got), 10.0), "the command was never applied"
    assert m.spin_until(lambda: plant.poll() is not None, 30.0)
    applied = [(s.step, s.u_applied) for s in got if s.u_applied != 0.0]
    assert {u for _k, u in applied} == {25.0}  # saturated, never unbounded
    first, last = applied[0][0], applied[-1][0]
    # Held for at most command_hold_s (50 steps at 1 kHz, plus the step it came in), then 0 V.
    assert 0 < last - first <= 51, applied
    assert got[-1].u_applied == 0.0
