"""The messages carry at least the fields of docs/interfaces.md, with their types."""

from __future__ import annotations

import pytest

import fxts_msgs.msg as m

# docs/interfaces.md, "Minimum fields" and the recorder's status (the contract users' scripts and
# recorded bags rely on).
CONTRACT = {
    "SegwayState": {
        "header": "std_msgs/Header", "step": "uint64", "p": "double", "v": "double",
        "theta": "double", "omega": "double",
    },
    "VoltageCommand": {
        "header": "std_msgs/Header", "step": "uint64", "u": "double", "u_l": "double", "u_m": "double",
    },
    "PlannerReference": {
        "header": "std_msgs/Header", "period": "uint32", "period_s": "double",
        "z_reset": "double[4]", "z_target": "double[4]", "u_m": "double", "feasible": "boolean",
        "status": "uint8", "solve_time_s": "double", "plan_z": "sequence<double>",
        "plan_v": "sequence<double>",
    },
    "ControllerStatus": {
        "header": "std_msgs/Header", "step": "uint64", "period": "uint32", "h": "double",
        "slack": "double", "u_l": "double", "u_m": "double", "u": "double", "qp_status": "uint8",
        "solve_time_s": "double",
    },
    "StateCovariance": {"header": "std_msgs/Header", "step": "uint64", "covariance": "double[16]"},
    "RecorderStatus": {
        "header": "std_msgs/Header", "state": "uint8", "elapsed_s": "double", "clock_ns": "int64",
        "messages": "uint64", "topics": "sequence<string>", "counts": "sequence<uint64>",
        "final_nodes": "sequence<string>", "complete_nodes": "sequence<string>", "live_view": "string",
        "bag": "string",
    },
}

CONSTANTS = {
    "PlannerReference": ["STATUS_OPTIMAL", "STATUS_SHIFTED", "STATUS_INFEASIBLE"],
    "ControllerStatus": [
        "QP_SOLVED", "QP_RELAXED", "QP_FALLBACK", "QP_STALE_REFERENCE", "QP_BAD_INPUT", "QP_NO_REFERENCE",
    ],
    "RecorderStatus": ["STATE_READY", "STATE_RECORDING", "STATE_DRAINING", "STATE_DONE"],
}


@pytest.mark.parametrize("type_name", sorted(CONTRACT))
def test_fields_match_the_contract(type_name: str) -> None:
    fields = getattr(m, type_name).get_fields_and_field_types()
    for name, kind in CONTRACT[type_name].items():
        assert fields.get(name) == kind, f"{type_name}.{name}: {fields.get(name)} != {kind}"


@pytest.mark.parametrize("type_name", sorted(CONSTANTS))
def test_status_codes_are_named_and_distinct(type_name: str) -> None:
    cls = getattr(m, type_name)
    values = [getattr(cls, c) for c in CONSTANTS[type_name]]
    assert len(set(values)) == len(values)


def test_core_status_codes_equal_the_message_constants() -> None:
    """The ROS-free cores and the messages name the same numbers (the nodes copy them across)."""
    from fxts_controller import status as ctl
    from fxts_planner import status as plan

    for name in ("SOLVED", "RELAXED", "FALLBACK", "STALE_REFERENCE", "BAD_INPUT", "NO_REFERENCE"):
        assert getattr(ctl, name) == getattr(m.ControllerStatus, f"QP_{name}"), name
    for name in ("OPTIMAL", "SHIFTED", "INFEASIBLE"):
        assert getattr(plan, name) == getattr(m.PlannerReference, f"STATUS_{name}"), name


def test_the_controllers_mode_codes_are_the_message_constants() -> None:
    """ControllerStatus.mode carries the ROS-free core's code as it is."""
    from fxts_controller.controller import MODE_CODES

    assert MODE_CODES == {"fxt": m.ControllerStatus.MODE_FXT, "exponential": m.ControllerStatus.MODE_EXPONENTIAL,
                          "off": m.ControllerStatus.MODE_OFF}
