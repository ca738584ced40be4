"""segway_sim's parameters: one row each, with its default, description and limits.

Plain data (ROS-free): the node declares this table (:mod:`fxts_ros.params`), the scenario
files are checked against it and ``settings_from`` before anything starts, and the sweeps use
the same mapping without ROS.
"""

from __future__ import annotations

from fxts_ros.param_table import Param
from segway_sim.realism import MISMATCH_RANGE
from segway_sim.settings import PlantSettings

__all__ = ["PARAMS"]

_D = PlantSettings()
PARAMS = (
    Param("x0", list(_D.x0), "Initial state [p m, v m/s, theta rad, omega rad/s]."),
    Param("dt", _D.dt, "Integration step [s], a whole number of ns (1e-4: 10 kHz).", min_value=1e-9, max_value=1.0),
    Param("u_max", _D.u_max, "Input saturation |u| <= u_max [V].", read_only=False, min_value=1e-9, max_value=1e3),
    Param("mode", _D.mode, "lockstep (wait for each command; deterministic) or realtime (wall clock)."),
    Param("duration_s", _D.duration_s, "Simulated time after which the plant stops by itself [s]; 0: never."),
    Param("command_timeout_s", _D.command_timeout_s, "Lockstep: wall time to wait for a command [s].", read_only=False),
    Param("command_hold_s", _D.command_hold_s,
          "Realtime: longest a command is applied without a newer one [s]; then 0 V.", read_only=False),
    Param("expected_subscribers", _D.expected_subscribers, "State subscriptions to wait for before step 0."),
    Param("expected_readers", None, "Node names that must be among those subscriptions (default: any).",
          type="string_array"),
    Param("expected_boundary_readers", None, "Node names that must subscribe segway/boundary_state before step 0.",
          type="string_array"),
    Param("start_timeout_s", _D.start_timeout_s, "Wall time to wait for the subscribers [s]."),
    Param("period_s", _D.period_s, "The planning period T [s]: the state at each planning instant also goes out on "
          "segway/boundary_state; 0: never.", min_value=0.0, max_value=3600.0),
    Param("input_delay_s", _D.input_delay_s, "Input delay [s], a whole number of steps d: the command for step k is "
          "applied over step k + d, 0 V before; 0: none.", min_value=0.0, max_value=1.0),
    *(Param(f"mismatch_{name}", 1.0, f"Model mismatch: the plant's {what} times this factor (1.0: the model the "
            "controller and planner use).", min_value=MISMATCH_RANGE[0], max_value=MISMATCH_RANGE[1])
      for name, what in (("input_gain", "input coefficients (torque per volt)"),
                         ("damping", "velocity coefficients (back EMF, friction)"),
                         ("gravity", "gravity coefficients (the sin(theta) terms)"),
                         ("centripetal", "omega^2 coefficients"),
                         ("inertia", "mass-matrix constant of both denominators (24.7)"))),
    Param("disturbance", _D.disturbance, "Disturbance added to v' and omega': none, constant, steps or noise "
          "(seeded, uniform within disturbance_bound)."),
    Param("disturbance_bound", list(_D.disturbance_bound),
          "Bound [a_v m/s^2, a_omega rad/s^2] of the disturbance; every profile stays within it."),
    Param("disturbance_value", list(_D.disturbance_value), "constant: [a_v m/s^2, a_omega rad/s^2]."),
    Param("disturbance_steps", None, "steps: [t_s, a_v, a_omega, ...], each value from its time on (0 before).",
          type="double_array"),
    Param("disturbance_hold_s", _D.disturbance_hold_s, "noise: each value held this long [s], a whole number of "
          "steps.", min_value=1e-9, max_value=3600.0),
    Param("disturbance_seed", _D.disturbance_seed, "noise: the seed (the same seed, the same disturbance).",
          min_value=0, max_value=2**31 - 1),
)
