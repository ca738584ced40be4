"""segway_sensor's parameters: one row each, with its default, description and limits (ROS-free)."""

from __future__ import annotations

from dataclasses import fields

from fxts_ros.param_table import Param
from segway_sim.sensor import RATE_MAX_HZ, RATE_MIN_HZ, SensorSettings

__all__ = ["PARAMS", "settings_from"]

_D = SensorSettings()
_DOCS = {
    "std": "Standard deviation of the Gaussian noise of the {what} (0: none).",
    "bias": "Constant offset of the {what}.",
    "quantum": "Resolution of the {what} (0: not quantised).",
}
_WHAT = {"encoder_position": "wheel encoder angles [rad]", "encoder_velocity": "wheel encoder rates [rad/s]",
         "gyro": "IMU pitch rate [rad/s]", "pitch": "IMU pitch [rad] (with measure_pitch)"}
PARAMS = (
    Param("rate_hz", _D.rate_hz, "Measurements per second; the period must be a whole number of plant steps.",
          min_value=RATE_MIN_HZ, max_value=RATE_MAX_HZ),
    Param("seed", _D.seed, "Seed of the noise: the same seed, the same readings.", min_value=0, max_value=2**31 - 1),
    Param("wheel_radius_m", _D.wheel_radius_m, "Wheel radius [m]: the encoders read p / r - theta.",
          min_value=0.01, max_value=2.0),
    Param("measure_pitch", _D.measure_pitch, "Whether the IMU also reports its pitch (Imu.orientation)."),
    *(Param(f.name, f.default, _DOCS[f.name.rsplit("_", 1)[1]].format(what=_WHAT[f.name.rsplit("_", 1)[0]]))
      for f in fields(SensorSettings) if f.name.rsplit("_", 1)[0] in _WHAT),
    Param("expected_subscribers", [0, 0], "Readers of segway/imu and segway/joint_states to wait for before "
          "the first reading is published."),
)


def settings_from(values: dict[str, object]) -> SensorSettings:
    """Map parameter values onto validated settings (raises ValueError)."""
    return SensorSettings.from_mapping(values)
