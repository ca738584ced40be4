"""An extended Kalman filter of the Segway's state from its wheel encoders and IMU (ROS-free).

Process model: the plant itself. :meth:`Ekf.predict` takes one plant step with the saturated command, by
the same classical RK4 on the same equations (:func:`fxts_kernels.segway.dynamics`, the single source of
:mod:`segway_sim.model`), so that with no noise and no mismatch the prediction is the plant's next state,
bit for bit. Its Jacobian is the exact derivative of that RK4 step (not of a cheaper discretisation):
with ``A(x) = df/dx + dg/dx u`` (:func:`segway_sim.model.jacobian_terms`) and the stages ``k_i``,

    dk1 = A(x),  dk2 = A(x + dt/2 k1) (I + dt/2 dk1),  dk3 = A(x + dt/2 k2) (I + dt/2 dk2),
    dk4 = A(x + dt k3) (I + dt dk3),  F = I + dt/6 (dk1 + 2 dk2 + 2 dk3 + dk4)

(``tests/fxts_estimator/test_ekf.py`` checks it against central differences of the plant's step).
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
from fxts_kernels.segway import dynamics
from segway_sim.model import jacobian_terms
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


Terms = tuple[float, float, float, float, float, float]
Rows = tuple[tuple[float, float, float, float], ...]


def _a(v: float, th: float, om: float, u: float) -> Terms:
    """The six non-constant entries of ``A(x) = df/dx + dg/dx u``: rows 1 and 3, columns v, theta and omega
    (``A[0, 1] = A[2, 3] = 1``, every other entry 0)."""
    f11, f12, f13, f31, f32, f33, g12, g32 = jacobian_terms(v, th, om)
    return f11, f12 + g12 * u, f13, f31, f32 + g32 * u, f33


def _first(a: Terms) -> Rows:
    """``A`` as rows."""
    a11, a12, a13, a31, a32, a33 = a
    return ((0.0, 1.0, 0.0, 0.0), (0.0, a11, a12, a13), (0.0, 0.0, 0.0, 1.0), (0.0, a31, a32, a33))


def _stage(a: Terms, b: Rows, h: float) -> Rows:
    """``A (I + h B)`` for the sparse ``A`` of :func:`_a` and a full ``B``, on plain floats: rows 0 and 2 of
    ``A`` pick rows 1 and 3 of ``I + h B``. At 10 kHz a numpy call per product costs more than this."""
    a11, a12, a13, a31, a32, a33 = a
    _, (b10, b11, b12, b13), (b20, b21, b22, b23), (b30, b31, b32, b33) = b
    c10, c11, c12, c13 = h * b10, 1.0 + h * b11, h * b12, h * b13
    c20, c21, c22, c23 = h * b20, h * b21, 1.0 + h * b22, h * b23
    c30, c31, c32, c33 = h * b30, h * b31, h * b32, 1.0 + h * b33
    return ((c10, c11, c12, c13),
            (a11 * c10 + a12 * c20 + a13 * c30, a11 * c11 + a12 * c21 + a13 * c31,
             a11 * c12 + a12 * c22 + a13 * c32, a11 * c13 + a12 * c23 + a13 * c33),
            (c30, c31, c32, c33),
            (a31 * c10 + a32 * c20 + a33 * c30, a31 * c11 + a32 * c21 + a33 * c31,
             a31 * c12 + a32 * c22 + a33 * c32, a31 * c13 + a32 * c23 + a33 * c33))


def rk4_jacobian(x: Sequence[float], u: float, dt: float) -> tuple[State, FloatArray]:
    """The plant's RK4 step from ``x`` with ``u`` held over ``dt`` and its exact Jacobian ``dx'/dx``.

    The step is :func:`fxts_kernels.segway.rk4_step`'s arithmetic, so ``x'`` equals it bit for bit.
    """
    p, v, th, om = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
    h2 = 0.5 * dt
    k1 = dynamics(p, v, th, om, u)
    x2 = (p + h2 * k1[0], v + h2 * k1[1], th + h2 * k1[2], om + h2 * k1[3])
    k2 = dynamics(*x2, u)
    x3 = (p + h2 * k2[0], v + h2 * k2[1], th + h2 * k2[2], om + h2 * k2[3])
    k3 = dynamics(*x3, u)
    x4 = (p + dt * k3[0], v + dt * k3[1], th + dt * k3[2], om + dt * k3[3])
    k4 = dynamics(*x4, u)
    s = dt / 6.0
    nxt = (
        p + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        v + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        th + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        om + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )
    d1 = _first(_a(v, th, om, u))
    d2 = _stage(_a(x2[1], x2[2], x2[3], u), d1, h2)
    d3 = _stage(_a(x3[1], x3[2], x3[3], u), d2, h2)
    d4 = _stage(_a(x4[1], x4[2], x4[3], u), d3, dt)
    f = np.array([[e1 + 2.0 * (e2 + e3) + e4 for e1, e2, e3, e4 in zip(r1, r2, r3, r4, strict=True)]
                  for r1, r2, r3, r4 in zip(d1, d2, d3, d4, strict=True)])
    f *= s
    f += _I4
    return nxt, f


class Ekf:
    """The filter: :meth:`predict` once per plant step, :meth:`update` at each measurement."""

    def __init__(self, settings: EkfSettings) -> None:
        self.settings = settings.validate()
        self.h = measurement_matrix(wheel_radius_m=settings.wheel_radius_m, measure_pitch=settings.measure_pitch)
        self.r = np.diag(np.square(settings.measurement_std()))
        self.q = np.diag(np.square(settings.process_noise)) * settings.dt
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimate and covariance."""
        s = self.settings
        self.x: State = tuple(float(v) for v in s.x0)  # type: ignore[assignment]
        self.p = np.diag(np.square(s.initial_std))

    def predict(self, u: float) -> State:
        """One plant step with the command ``u`` (saturated as the plant saturates it)."""
        u_max = self.settings.u_max
        u = u_max if u > u_max else -u_max if u < -u_max else u
        self.x, f = rk4_jacobian(self.x, u, self.settings.dt)
        self.p = f @ self.p @ f.T + self.q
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
        self.p = a @ p @ a.T + k @ self.r @ k.T
        self.x = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        return self.x

    def nees(self, x_true: Sequence[float]) -> float:
        """Normalised estimation error squared ``e^T P^-1 e`` (chi-square with 4 degrees of freedom
        when the filter is consistent)."""
        e = np.asarray(x_true, dtype=float) - np.array(self.x)
        return float(e @ np.linalg.solve(self.p, e))
