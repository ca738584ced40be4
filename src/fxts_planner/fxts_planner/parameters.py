"""fxts_planner's parameters, and their mapping onto :class:`MpcSettings`.

Plain data (ROS-free): the node declares this table (:mod:`fxts_ros.params`), the scenario
files are checked against it and ``settings_from`` before anything starts, and the sweeps use
the same mapping without ROS.
"""

from __future__ import annotations

from fxts_planner.mpc import MpcSettings
from fxts_ros.param_table import Param

__all__ = ["PARAMS", "settings_from"]

_D = MpcSettings()
PARAMS = (
    Param("period_s", _D.period_s, "Planning period T [s] (the paper: 0.2 s, i.e. 5 Hz)."),
    Param("horizon", _D.horizon, "Horizon N in periods."),
    Param("c", _D.c, "Radius of C: the reset stays within c of the state, and X_T shrinks by c."),
    Param("d", _D.d, "Radius of D: the reference moves at most d - c per period."),
    Param("x_t_bounds", list(_D.x_t_bounds), "Half-widths of the box X_T [m, m/s, rad, rad/s]."),
    Param("um_max", _D.um_max, "Bound of the planner's input |u_m| <= um_max [V] (U_m)."),
    Param("q_diag", list(_D.q_diag), "Diagonal of the stage weight Q."),
    Param("r_weight", _D.r, "Input weight R."),
    Param("qf_diag", list(_D.qf_diag), "Diagonal of the terminal weight Q_f."),
    Param("terminal", _D.terminal, "Terminal set X_F: origin ({0}, the paper) or none."),
    Param("backend", _D.backend, "SOCP backend: clarabel (direct API, default) or cvxpy (DPP)."),
    Param("reset_weight", _D.reset_weight,
          "DEVIATION from the paper when > 0: adds reset_weight * ||z_0 - x||^2 to the cost (>= 0; 0 = the paper)."),
    Param("reset_weight_c2", _D.reset_weight_c2,
          "DEVIATION from the paper when > 0: the reset weight in units of 1/c^2 (adds reset_weight_c2 / c^2; >= 0; 0 = the paper)."),
    Param("reset_radius", 0.0,
          "DEVIATION from the paper when in (0, c): the reset cone ||z_0 - x|| <= reset_radius; 0 (default) means = c, the paper."),
    Param("lockstep", True, "true: plan exactly on boundary states; false (realtime): on the first state at or after each boundary."),
    Param("expected_subscribers", 0, "Matched subscriptions of fxts/reference to wait for before the first plan.",
          min_value=0, max_value=1000),
    Param("start_timeout_s", 30.0, "Wall time to wait for expected_subscribers [s]."),
)


def settings_from(values: dict[str, object]) -> MpcSettings:
    """Map ROS parameter values onto validated settings (raises ValueError)."""
    return MpcSettings(
        period_s=float(values["period_s"]),  # type: ignore[arg-type]
        horizon=int(values["horizon"]),  # type: ignore[call-overload]
        c=float(values["c"]),  # type: ignore[arg-type]
        d=float(values["d"]),  # type: ignore[arg-type]
        x_t_bounds=tuple(values["x_t_bounds"]),  # type: ignore[arg-type]
        um_max=float(values["um_max"]),  # type: ignore[arg-type]
        q_diag=tuple(values["q_diag"]),  # type: ignore[arg-type]
        r=float(values["r_weight"]),  # type: ignore[arg-type]
        qf_diag=tuple(values["qf_diag"]),  # type: ignore[arg-type]
        terminal=str(values["terminal"]),  # type: ignore[arg-type]
        backend=str(values["backend"]),  # type: ignore[arg-type]
        reset_weight=float(values["reset_weight"]),  # type: ignore[arg-type]
        reset_weight_c2=float(values["reset_weight_c2"]),  # type: ignore[arg-type]
        # ROS parameters cannot be None: 0.0 stands for MpcSettings' None (the radius c).
        reset_radius=float(values["reset_radius"]) or None,  # type: ignore[arg-type]
    )
