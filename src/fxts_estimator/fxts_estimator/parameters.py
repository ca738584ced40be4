"""fxts_estimator's parameters: one row each, with its default, description and limits (ROS-free)."""

from __future__ import annotations

from fxts_ros.param_table import Param

from fxts_estimator.ekf import EkfSettings

__all__ = ["PARAMS", "settings_from"]

_D = EkfSettings()
PARAMS = (
    Param("dt", _D.dt, "The plant's integration step [s]: one prediction per step (segway_sim.dt).",
          min_value=1e-9, max_value=1.0),
    Param("u_max", _D.u_max, "The plant's input saturation [V] (segway_sim.u_max).", min_value=1e-9, max_value=1e3),
    Param("x0", list(_D.x0), "Initial estimate [p m, v m/s, theta rad, omega rad/s]."),
    Param("initial_std", list(_D.initial_std), "Standard deviation of the initial estimate's error, per state (> 0)."),
    Param("process_noise", list(_D.process_noise),
          "Process noise density per state [unit/sqrt(s)]: Q = diag(q^2) dt per step (>= 0)."),
    Param("rate_hz", _D.rate_hz, "The sensor's rate [Hz] (segway_sensor.rate_hz): a reading is due at each 1/rate_hz.",
          min_value=100.0, max_value=10_000.0),
    Param("wheel_radius_m", _D.wheel_radius_m, "The sensor's wheel radius [m] (segway_sensor.wheel_radius_m).",
          min_value=0.01, max_value=2.0),
    Param("measure_pitch", _D.measure_pitch, "Whether the sensor reports the pitch (segway_sensor.measure_pitch)."),
    Param("encoder_position_std", _D.encoder_position_std, "Assumed error of the encoder angles [rad] (> 0)."),
    Param("encoder_velocity_std", _D.encoder_velocity_std, "Assumed error of the wheel rates [rad/s] (> 0)."),
    Param("gyro_std", _D.gyro_std, "Assumed error of the pitch rate [rad/s] (> 0)."),
    Param("pitch_std", _D.pitch_std, "Assumed error of the pitch [rad] (> 0; with measure_pitch)."),
    Param("period_s", 0.2, "The planning period T [s]: the estimate at each i T also goes out on "
          "segway/boundary_state_estimate.", min_value=1e-6, max_value=3600.0),
    Param("lockstep", True, "true: each estimate waits for the reading due at its step; false (realtime): a reading "
          "not there yet is skipped."),
    Param("expected_subscribers", [0, 0, 0], "Readers of the estimate, the boundary estimate and the covariance to "
          "wait for before the first estimate is published."),
)


def settings_from(values: dict[str, object]) -> EkfSettings:
    """Map parameter values onto validated settings (raises ValueError)."""
    return EkfSettings.from_mapping(values)
