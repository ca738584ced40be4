"""What the Segway measures of its true state: wheel encoders and an IMU, with noise, bias and quantisation.

ROS-free: the sensor node (:mod:`segway_sim.sensor_node`) converts these numbers to messages, and the
estimator (``fxts_estimator``) takes its measurement model from :func:`measurement_matrix`, the single
source of what the sensor measures.

Channels, in the order of :data:`CHANNELS` (the planar model moves both wheels alike, so the left and the
right encoder read the same quantity, each with its own noise):

* ``left_wheel_position``, ``right_wheel_position`` [rad]: the wheel's angle relative to the body, as an
  encoder on the body's motor shaft reads it: ``p / r - theta`` (the wheel rolls ``p / r`` in the world,
  the body it is mounted on has pitched by ``theta`` about the same axis);
* ``left_wheel_velocity``, ``right_wheel_velocity`` [rad/s]: its rate, ``v / r - omega``;
* ``pitch_rate`` [rad/s]: the IMU's gyroscope about the wheel axis, ``omega``;
* ``pitch`` [rad], only with ``measure_pitch``: the IMU's own attitude estimate (accelerometer and
  gyroscope fused on the IMU). Off by default: the earlier ROS 1 graph had no pitch channel, and without
  it the state is still observable (the pitch enters the measured pitch rate's derivative through
  gravity; ``tests/segway_sim/test_sensor.py`` checks the rank).

Every channel is linear in the state, so the measurement model is a constant matrix ``H``. The wheel
radius is not among the published model's coefficients (they are lumped), so it is a stated parameter:
0.195 m by default, the radius of the Ninebot Segway's wheel.

A reading is ``quantum * round((h(x) + bias + noise) / quantum)`` (quantum 0: none), the noise Gaussian
with the channel's standard deviation, drawn from one seeded generator in channel order: the same seed
gives the same readings, bit for bit. Measurements are taken at ``rate_hz``, on the first plant state at
or after every sensor instant ``j / rate_hz`` (every state at that instant when the period is a whole
number of plant steps, as :meth:`SensorSettings.check_step` demands).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["CHANNELS", "SensorModel", "SensorSettings", "measurement_matrix"]

FloatArray = npt.NDArray[np.float64]

CHANNELS = ("left_wheel_position", "right_wheel_position", "left_wheel_velocity", "right_wheel_velocity",
            "pitch_rate", "pitch")
"""Every channel the sensor can have, in measurement order (``pitch`` only with ``measure_pitch``)."""

GROUPS = ("encoder_position", "encoder_velocity", "gyro", "pitch")
"""The noise groups: each has ``<group>_std``, ``<group>_bias`` and ``<group>_quantum``."""
_GROUP_OF = ("encoder_position", "encoder_position", "encoder_velocity", "encoder_velocity", "gyro", "pitch")

RATE_MIN_HZ, RATE_MAX_HZ = 100.0, 10_000.0


@dataclass(frozen=True)
class SensorSettings:
    """The sensor's rate, geometry and error model (every error off: an ideal sensor)."""

    rate_hz: float = 1000.0
    """Measurements per second, 100 to 10 000, a period of a whole number of plant steps."""
    seed: int = 0
    """Seed of the noise generator: the same seed, the same readings."""
    wheel_radius_m: float = 0.195
    """Wheel radius r [m] (the encoders read ``p / r - theta``)."""
    measure_pitch: bool = False
    """Whether the IMU also reports its pitch (its own attitude estimate)."""
    encoder_position_std: float = 0.0
    """Standard deviation of the encoder angle noise [rad]."""
    encoder_position_bias: float = 0.0
    """Constant offset of the encoder angle [rad]."""
    encoder_position_quantum: float = 0.0
    """Encoder resolution [rad] (2 pi / counts per revolution); 0: not quantised."""
    encoder_velocity_std: float = 0.0
    """Standard deviation of the wheel rate noise [rad/s]."""
    encoder_velocity_bias: float = 0.0
    """Constant offset of the wheel rate [rad/s]."""
    encoder_velocity_quantum: float = 0.0
    """Resolution of the wheel rate [rad/s]; 0: not quantised."""
    gyro_std: float = 0.0
    """Standard deviation of the pitch rate noise [rad/s]."""
    gyro_bias: float = 0.0
    """Constant gyroscope bias [rad/s]."""
    gyro_quantum: float = 0.0
    """Gyroscope resolution [rad/s]; 0: not quantised."""
    pitch_std: float = 0.0
    """Standard deviation of the pitch noise [rad] (with ``measure_pitch``)."""
    pitch_bias: float = 0.0
    """Constant pitch offset [rad]."""
    pitch_quantum: float = 0.0
    """Pitch resolution [rad]; 0: not quantised."""

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels measured, in order."""
        return CHANNELS if self.measure_pitch else CHANNELS[:-1]

    @property
    def period_ns(self) -> int:
        """The sensor period in integer nanoseconds."""
        return round(1e9 / self.rate_hz)

    def group_values(self, kind: str) -> tuple[float, ...]:
        """``std``, ``bias`` or ``quantum`` of every measured channel, in channel order."""
        return tuple(float(getattr(self, f"{g}_{kind}")) for g in _GROUP_OF[: len(self.channels)])

    def variances(self) -> tuple[float, ...]:
        """Each channel's error variance about its bias: noise plus quantisation (``quantum^2 / 12``)."""
        return tuple(s * s + q * q / 12.0 for s, q in zip(self.group_values("std"), self.group_values("quantum"),
                                                            strict=True))

    def validate(self) -> SensorSettings:
        """Raise ValueError naming the parameter and the rule; return self when valid."""
        if not (math.isfinite(self.rate_hz) and RATE_MIN_HZ <= self.rate_hz <= RATE_MAX_HZ):
            msg = f"segway_sensor.rate_hz must be between {RATE_MIN_HZ:g} and {RATE_MAX_HZ:g} Hz (got {self.rate_hz})"
            raise ValueError(msg)
        if abs(1e9 / self.rate_hz - self.period_ns) > 1e-6:
            msg = f"segway_sensor.rate_hz must give a period of a whole number of ns (got {self.rate_hz})"
            raise ValueError(msg)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            msg = f"segway_sensor.seed must be an integer >= 0 (got {self.seed!r})"
            raise ValueError(msg)
        if not (math.isfinite(self.wheel_radius_m) and 0.01 <= self.wheel_radius_m <= 2.0):
            msg = f"segway_sensor.wheel_radius_m must be between 0.01 and 2 m (got {self.wheel_radius_m})"
            raise ValueError(msg)
        for g in GROUPS:
            for kind in ("std", "quantum"):
                value = getattr(self, f"{g}_{kind}")
                if not (math.isfinite(value) and value >= 0.0):
                    msg = f"segway_sensor.{g}_{kind} must be finite and >= 0 (got {value})"
                    raise ValueError(msg)
            bias = getattr(self, f"{g}_bias")
            if not math.isfinite(bias):
                msg = f"segway_sensor.{g}_bias must be finite (got {bias})"
                raise ValueError(msg)
        return self

    def check_step(self, dt: float) -> None:
        """Raise ValueError unless the sensor period is a whole number (>= 1) of plant steps ``dt``."""
        n = 1.0 / (self.rate_hz * dt)
        if round(n) < 1 or abs(n - round(n)) > 1e-9 * n:
            msg = (f"segway_sensor.rate_hz ({self.rate_hz:g}) must divide the plant's rate 1/dt ({1.0 / dt:g} Hz): "
                   "a sensor period of a whole number of plant steps")
            raise ValueError(msg)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SensorSettings:
        """Build and validate from parameter values (unknown keys are ignored)."""
        kwargs = {f.name: values[f.name] for f in fields(cls) if f.name in values}
        return cls(**kwargs).validate()


def measurement_matrix(*, wheel_radius_m: float, measure_pitch: bool) -> FloatArray:
    """``H`` with ``y = H x`` for the ideal sensor (rows in channel order, columns ``[p, v, theta, omega]``)."""
    r = 1.0 / wheel_radius_m
    rows = [[r, 0.0, -1.0, 0.0], [r, 0.0, -1.0, 0.0], [0.0, r, 0.0, -1.0], [0.0, r, 0.0, -1.0],
            [0.0, 0.0, 0.0, 1.0]]
    if measure_pitch:
        rows.append([0.0, 0.0, 1.0, 0.0])
    return np.array(rows)


class SensorModel:
    """Readings of the true state: ``measure(x)`` for each sensor instant, in order."""

    def __init__(self, settings: SensorSettings) -> None:
        self.settings = settings.validate()
        self.h = measurement_matrix(wheel_radius_m=settings.wheel_radius_m, measure_pitch=settings.measure_pitch)
        self._rows = [tuple(float(v) for v in row) for row in self.h]
        self._std = settings.group_values("std")
        self._bias = settings.group_values("bias")
        self._quantum = settings.group_values("quantum")
        self._noisy = any(self._std)
        self._rng = np.random.default_rng(settings.seed)

    def ideal(self, x: tuple[float, float, float, float] | FloatArray) -> tuple[float, ...]:
        """``H x``: what an error-free sensor reads."""
        p, v, th, om = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        return tuple(a * p + b * v + c * th + d * om for a, b, c, d in self._rows)

    def measure(self, x: tuple[float, float, float, float] | FloatArray) -> tuple[float, ...]:
        """One reading of every channel (draws the next noise sample of each)."""
        noise = self._rng.standard_normal(len(self._rows)).tolist() if self._noisy else [0.0] * len(self._rows)
        out = []
        for y, s, b, q, n in zip(self.ideal(x), self._std, self._bias, self._quantum, noise, strict=True):
            y = y + b + s * n
            out.append(q * round(y / q) if q > 0.0 else y)
        return tuple(out)
