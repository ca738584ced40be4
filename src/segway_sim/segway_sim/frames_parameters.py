"""segway_frames' parameters: one row each, with its default, description and limits (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass

from fxts_ros.param_table import Param
from segway_sim.frames import Geometry

__all__ = ["PARAMS", "FramesSettings", "settings_from"]

RATE_MIN_HZ, RATE_MAX_HZ = 1.0, 1000.0


@dataclass(frozen=True)
class FramesSettings:
    rate_hz: float = 50.0
    wheel_radius_m: float = Geometry.wheel_radius_m

    def validate(self) -> FramesSettings:
        if not RATE_MIN_HZ <= self.rate_hz <= RATE_MAX_HZ:
            msg = f"segway_frames.rate_hz must be between {RATE_MIN_HZ:g} and {RATE_MAX_HZ:g} (got {self.rate_hz})"
            raise ValueError(msg)
        try:
            Geometry(wheel_radius_m=self.wheel_radius_m).validate()
        except ValueError as exc:
            raise ValueError(f"segway_frames.{exc}") from None
        return self

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


_D = FramesSettings()
PARAMS = (
    Param("rate_hz", _D.rate_hz, "Transforms per second of simulated time (on the first state at or after each "
          "instant).", min_value=RATE_MIN_HZ, max_value=RATE_MAX_HZ),
    Param("wheel_radius_m", _D.wheel_radius_m, "Wheel radius [m] of the drawn robot and of its wheel joints "
          "(p / r - theta); the sensor's when the run has one.", min_value=0.01, max_value=2.0),
    Param("expected_subscribers", [0, 0], "Readers of tf and robot_description to wait for before the first "
          "transforms are published."),
)


def settings_from(values: dict[str, object]) -> FramesSettings:
    """Map parameter values onto validated settings (raises ValueError)."""
    return FramesSettings(rate_hz=float(values["rate_hz"]),  # type: ignore[arg-type]
                          wheel_radius_m=float(values["wheel_radius_m"])).validate()  # type: ignore[arg-type]
