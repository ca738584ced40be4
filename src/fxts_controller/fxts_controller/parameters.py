"""fxts_controller's parameters, and their mapping onto :class:`ControllerSettings`.

Plain data (ROS-free): the node declares this table (:mod:`fxts_ros.params`), the scenario
files are checked against it and ``settings_from`` before anything starts, and the sweeps use
the same mapping without ROS.
"""

from __future__ import annotations

import math

from fxts_controller.controller import ControllerSettings
from fxts_controller.fxt_params import FxtParams
from fxts_ros.param_table import Param

__all__ = ["PARAMS", "settings_from"]

_C = ControllerSettings()
_F = FxtParams()
PARAMS = (
    Param("mode", _C.mode, "fxt (the paper's fixed-time QP), exponential (baseline) or off (u = u_m).", read_only=False),
    Param("period_s", _F.period_s, "Planning period T [s]; must match fxts_planner."),
    Param("c", _F.c, "Radius of C_i: the target set around z_i."),
    Param("d", _F.d, "Radius of D_i: where the fixed-time guarantee starts."),
    Param("u_max", _C.u_max, "Input bound |u| <= u_max [V]."),
    Param("mu", _F.mu, "Fixed-time exponent mu > 1 (gamma1,2 = 1 +- 1/mu)."),
    Param("k", _F.k, "Fixed-time parameter 0 < k < 1."),
    Param("r", _F.r, "Fixed-time parameter 0 < r < 1 (the paper's typewriter r)."),
    Param("alpha_rule", _F.alpha_rule, "Gain rule: paper (max of both bounds) or matlab (mu k/((1-k)T))."),
    Param("time_margin", _F.time_margin, "Design the settling time for time_margin * T, 0 < time_margin <= 1."),
    Param("w_delta", _C.w_delta, "Quadratic weight of the slack delta.", read_only=False),
    Param("c_delta", _C.c_delta, "Linear weight of the slack delta (the paper's cost weight c).", read_only=False),
    Param("slack_bound", _C.slack_bound, "Slack bound: none, or assumption3 (delta <= 2 alpha r_bar)."),
    Param("barrier_weights", list(_C.barrier_weights),
          "Diagonal W of the barrier h = c^2/2 - e'We/2, every entry >= 1 so {h >= 0} lies in the paper's ball."),
    Param("exp_rate_rule", str(_C.exp_rate_rule), "Exponential baseline rate: matched, or a number [1/s]."),
    Param("reference", _C.reference,
          "Barrier reference: target (the period's end point z_i, the paper) or moving (DEVIATION: the plan's z(t))."),
    Param("slack_floor", _C.slack_floor,
          "DEVIATION from the paper when > 0: the slack enters as delta max(|h|, slack_floor c^2/2) (>= 0; 0 = the paper)."),
    Param("solver", _C.solver, "QP solver: closed_form (exact, default) or osqp."),
    Param("lockstep", True, "true: on boundary states wait for that period's plan; false: realtime."),
    Param(
        "reference_timeout_s", 5.0,
        "Lockstep: wall time to wait for a plan before going STALE [s] (the first plan: at least start_timeout_s).",
    ),
    Param("expected_subscribers", [0, 0],
          "Matched subscriptions [segway/voltage, fxts/controller_status] to wait for before the first command."),
    Param("start_timeout_s", 30.0, "Wall time to wait for expected_subscribers [s]."),
)


def settings_from(values: dict[str, object]) -> ControllerSettings:
    """Map ROS parameter values onto validated settings (raises ValueError)."""
    rule_text = str(values["exp_rate_rule"])
    try:
        rule: str | float = float(rule_text)
    except ValueError:
        rule = rule_text
    fxt = FxtParams(
        mu=float(values["mu"]), k=float(values["k"]), r=float(values["r"]),  # type: ignore[arg-type]
        period_s=float(values["period_s"]), c=float(values["c"]), d=float(values["d"]),  # type: ignore[arg-type]
        alpha_rule=str(values["alpha_rule"]), time_margin=float(values["time_margin"]),  # type: ignore[arg-type]
    )
    weights = values["barrier_weights"]
    if len(weights) != 4:  # type: ignore[arg-type]
        msg = f"fxts_controller.barrier_weights needs 4 entries, one per Segway state (got {list(weights)})"  # type: ignore[call-overload]
        raise ValueError(msg)
    expected = values["expected_subscribers"]
    if len(expected) != 2 or any(int(n) < 0 for n in expected):  # type: ignore[arg-type,union-attr]
        msg = f"fxts_controller.expected_subscribers must be two counts >= 0 (got {list(expected)})"  # type: ignore[call-overload]
        raise ValueError(msg)
    timeout = float(values["reference_timeout_s"])  # type: ignore[arg-type]
    if not (math.isfinite(timeout) and timeout > 0):
        msg = f"fxts_controller.reference_timeout_s must be > 0 s (got {timeout})"
        raise ValueError(msg)
    return ControllerSettings(
        mode=str(values["mode"]), u_max=float(values["u_max"]), fxt=fxt,  # type: ignore[arg-type]
        w_delta=float(values["w_delta"]), c_delta=float(values["c_delta"]),  # type: ignore[arg-type]
        slack_bound=str(values["slack_bound"]), exp_rate_rule=rule, solver=str(values["solver"]),
        barrier_weights=tuple(float(w) for w in values["barrier_weights"]),  # type: ignore[attr-defined]
        slack_floor=float(values["slack_floor"]),  # type: ignore[arg-type]
        reference=str(values["reference"]),
    ).validate()
