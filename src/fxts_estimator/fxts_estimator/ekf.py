"""An extended Kalman filter of the Segway's state from its wheel encoders and IMU (ROS-free).

Process model: the plant itself. :meth:`Ekf.predict` takes one plant step with the saturated command, by
the same classical RK4 on the same equations (:func:`fxts_kernels.segway.dynamics`, the single source of
:mod:`segway_sim.model`), so that with no noise and no mismatch the prediction is the plant's next state,
bit for bit. Its Jacobian is the exact derivative of that RK4 step (not of a cheaper discretisation:
:func:`fxts_kernels.segway.rk4_jacobian`; ``tests/fxts_estimator/test_ekf.py`` checks it against central
differences of the plant's step). The prediction, state and covariance, is one compiled kernel
(:func:`fxts_kernels.segway.ekf_predict`) where numba is installed, the same function in Python where not.
Process noise: white noise of spectral density ``process_noise^2`` on each state, ``Q = diag(q^2) dt``
per step: it stands for whatever the model misses (mismatch, disturbances).

Measurement model: the sensor's own (:func:`segway_sim.sensor.measurement_matrix`), linear in the state,
with ``R = diag(std^2)`` per channel. The update is the Joseph form (the covariance stays symmetric and
positive definite whatever the gain's rounding). Biases are not estimated: a sensor bias is an error
the filter does not know of.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt
from fxts_kernels import jit, segway
from segway_sim.sensor import SensorSettings, measurement_matrix

__all__ = ["Ekf", "EkfSettings", "rk4_jacobian"]

FloatArray = npt.NDArray[np.float64]
State = tuple[float, float, float, float]

_I4 = np.eye(4)


@dataclass(frozen=True)
class EkfSettings:
    """What the filter assumes: the plant's step and saturation, the noise, the sensor's layout."""

    dt: float = 1e-4
    """The plant's integration step [s]: one prediction per plant step."""
    u_max: float = 25.0
    """The plant's input saturation [V]: the prediction applies ``clip(u, -u_max, u_max)``."""
    x0: tuple[float, float, float, float] = (-1.0, 0.0, 0.1, 0.3)
    """Initial estimate [p m, v m/s, theta rad, omega rad/s]."""
    initial_std: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.01)
    """Standard deviation of the initial estimate's error, per state."""
    process_noise: tuple[float, float, float, float] = (1e-4, 1e-2, 1e-4, 1e-2)
    """Spectral density (square root) of the process noise per state [unit/sqrt(s)]: ``Q = diag(q^2) dt``."""
    rate_hz: float = 1000.0
    """The sensor's rate: a measurement is due at every multiple of ``1 / rate_hz``."""
    wheel_radius_m: float = 0.195
    """The sensor's wheel radius [m] (its measurement model)."""
    measure_pitch: bool = False
    """Whether the sensor reports the pitch (its measurement model)."""
    encoder_position_std: float = 1e-3
    """Standard deviation assumed for the encoder angles [rad] (noise and quantisation)."""
    encoder_velocity_std: float = 1e-3
    """Standard deviation assumed for the wheel rates [rad/s]."""
    gyro_std: float = 1e-3
    """Standard deviation assumed for the pitch rate [rad/s]."""
    pitch_std: float = 1e-3
    """Standard deviation assumed for the pitch [rad] (with ``measure_pitch``)."""

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)

    def measurement_std(self) -> tuple[float, ...]:
        """The assumed standard deviation of every channel, in the sensor's channel order."""
        std = (self.encoder_position_std, self.encoder_position_std, self.encoder_velocity_std,
               self.encoder_velocity_std, self.gyro_std, self.pitch_std)
        return std if self.measure_pitch else std[:-1]

    def validate(self) -> EkfSettings:
        """Raise ValueError naming the parameter and the rule; return self when valid."""
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 1.0):
            msg = f"fxts_estimator.dt must be in (0, 1] s (got {self.dt})"
            raise ValueError(msg)
        if not (math.isfinite(self.u_max) and self.u_max > 0.0):
            msg = f"fxts_estimator.u_max must be > 0 V (got {self.u_max})"
            raise ValueError(msg)
        for name, low in (("x0", -math.inf), ("initial_std", 0.0), ("process_noise", 0.0)):
            values = getattr(self, name)
            if len(values) != 4 or not all(math.isfinite(v) and v >= low for v in values):
                rule = "4 finite numbers" if low == -math.inf else "4 finite numbers >= 0"
                msg = f"fxts_estimator.{name} must be {rule} (got {list(values)})"
                raise ValueError(msg)
        if not all(v > 0.0 for v in self.initial_std):
            msg = f"fxts_estimator.initial_std must be > 0 for every state (got {list(self.initial_std)})"
            raise ValueError(msg)
        for name in ("encoder_position_std", "encoder_velocity_std", "gyro_std", "pitch_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                msg = f"fxts_estimator.{name} must be finite and > 0 (a measurement with no error has no covariance; got {value})"
                raise ValueError(msg)
        # The sensor's own rules for its rate and radius, under this node's name.
        try:
            SensorSettings(rate_hz=self.rate_hz, wheel_radius_m=self.wheel_radius_m).validate()
            SensorSettings(rate_hz=self.rate_hz).check_step(self.dt)
        except ValueError as exc:
            msg = str(exc).replace("segway_sensor.", "fxts_estimator.")
            raise ValueError(msg) from None
        return self

    @classmethod
    def matching(cls, sensor: SensorSettings, **changes: Any) -> EkfSettings:
        """Settings whose measurement model and noise are those of ``sensor`` (its variances, noise and
        quantisation; a channel with neither gets 1e-6 of its unit, since ``R`` must be invertible)."""
        std = [math.sqrt(max(v, 1e-12)) for v in sensor.variances()]
        values: dict[str, Any] = {
            "rate_hz": sensor.rate_hz, "wheel_radius_m": sensor.wheel_radius_m, "measure_pitch": sensor.measure_pitch,
            "encoder_position_std": std[0], "encoder_velocity_std": std[2], "gyro_std": std[4],
        }
        if sensor.measure_pitch:
            values["pitch_std"] = std[5]
        values.update(changes)
        return cls(**values).validate()

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> EkfSettings:
        """Build and validate from parameter values (unknown keys are ignored)."""
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in values:
                v = values[f.name]
                kwargs[f.name] = tuple(float(x) for x in v) if f.name in ("x0", "initial_std", "process_noise") else v
        return cls(**kwargs).validate()


def rk4_jacobian(x: Sequence[float], u: float, dt: float) -> tuple[State, FloatArray]:
    """The plant's RK4 step from ``x`` with ``u`` held over ``dt`` and its exact Jacobian ``dx'/dx``
    (:func:`fxts_kernels.segway.rk4_jacobian`; the step equals :func:`fxts_kernels.segway.rk4_step` bit for bit)."""
    step = jit.compiled(segway.rk4_jacobian)
    nxt, rows = step((float(x[0]), float(x[1]), float(x[2]), float(x[3])), float(u), float(dt))
    return nxt, np.array(rows)


class Ekf:
    """The filter: :meth:`predict` once per plant step, :meth:`update` at each measurement."""

    def __init__(self, settings: EkfSettings) -> None:
        self.settings = settings.validate()
        self.h = measurement_matrix(wheel_radius_m=settings.wheel_radius_m, measure_pitch=settings.measure_pitch)
        self.r = np.diag(np.square(settings.measurement_std()))
        self.q = np.diag(np.square(settings.process_noise)) * settings.dt
        self._q_diag = np.ascontiguousarray(np.diag(self.q))
        # The prediction, compiled where numba is (fxts_kernels.jit): asked for here, not at import, so
        # that reading this module's settings (a scenario's check, the launcher) never loads numba.
        self._predict = jit.compiled(segway.ekf_predict)
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimate and covariance."""
        s = self.settings
        self.x: State = tuple(float(v) for v in s.x0)  # type: ignore[assignment]
        self.p = np.ascontiguousarray(np.diag(np.square(s.initial_std)))

    def predict(self, u: float) -> State:
        """One plant step with the command ``u`` (saturated as the plant saturates it): the state, and
        ``P = F P F^T + Q`` in place (:func:`fxts_kernels.segway.ekf_predict`)."""
        s = self.settings
        self.x = self._predict(self.x, self.p, float(u), s.dt, s.u_max, self._q_diag)
        return self.x

    def update(self, y: Sequence[float]) -> State:
        """Correct with one reading of every channel (in the sensor's channel order)."""
        h, p = self.h, self.p
        if len(y) != h.shape[0]:
            msg = f"a reading of {h.shape[0]} channels was expected, got {len(y)}"
            raise ValueError(msg)
        innovation = np.asarray(y, dtype=float) - h @ np.array(self.x)
        s = h @ p @ h.T + self.r
        k = np.linalg.solve(s, h @ p).T  # P H^T S^-1 (S and P symmetric)
        x = np.array(self.x) + k @ innovation
        a = _I4 - k @ h
        self.p = np.ascontiguousarray(a @ p @ a.T + k @ self.r @ k.T)  # C order: the prediction updates it in place
        self.x = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        return self.x

    def nees(self, x_true: Sequence[float]) -> float:
        """Normalised estimation error squared ``e^T P^-1 e`` (chi-square with 4 degrees of freedom
        when the filter is consistent)."""
        e = np.asarray(x_true, dtype=float) - np.array(self.x)
        return float(e @ np.linalg.solve(self.p, e))
