"""The EKF's pieces: its prediction is the plant's step, its Jacobian that step's derivative, its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fxts_estimator.ekf import Ekf, EkfSettings, rk4_jacobian
from fxts_kernels import segway
from segway_sim.model import jacobian_f, jacobian_g
from segway_sim.sensor import SensorSettings

STATES = [(-1.0, 0.0, 0.1, 0.3), (0.5, 1.2, -0.4, 2.0), (0.0, -2.0, 0.45, -6.0)]


@pytest.mark.parametrize("x", STATES)
@pytest.mark.parametrize("u", [0.0, 12.5, -25.0])
def test_the_prediction_is_the_plants_rk4_step_bit_for_bit(x: tuple[float, ...], u: float) -> None:
    nxt, _ = rk4_jacobian(x, u, 1e-4)
    assert nxt == segway.rk4_step(x, u, 1e-4)  # type: ignore[arg-type]


@pytest.mark.parametrize("x", STATES)
@pytest.mark.parametrize("dt", [1e-4, 1e-2])
def test_the_jacobian_is_the_derivative_of_the_rk4_step(x: tuple[float, ...], dt: float) -> None:
    """Central differences of the plant's step, step 1e-6: truncation about 1e-12, rounding about 1e-10."""
    _, f = rk4_jacobian(x, 7.0, dt)
    h = 1e-6
    fd = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        plus = np.array(segway.rk4_step(tuple(np.add(x, e)), 7.0, dt))
        minus = np.array(segway.rk4_step(tuple(np.subtract(x, e)), 7.0, dt))
        fd[:, j] = (plus - minus) / (2 * h)
    assert np.abs(f - fd).max() < 1e-8
    if dt > 1e-3:  # a first-order discretisation (I + dt A) is measurably off: the test tells them apart
        euler = np.eye(4) + dt * (jacobian_f(np.array(x)) + 7.0 * jacobian_g(np.array(x)))
        assert np.abs(euler - fd).max() > 1e-5


def test_the_prediction_saturates_the_command_as_the_plant_does() -> None:
    a, b = Ekf(EkfSettings(u_max=25.0)), Ekf(EkfSettings(u_max=25.0))
    assert a.predict(100.0) == b.predict(25.0)


def test_the_covariance_stays_symmetric_and_positive_definite() -> None:
    ekf = Ekf(EkfSettings())
    for k in range(2000):
        ekf.predict(3.0)
        if k % 10 == 0:
            ekf.update(tuple(ekf.h @ np.array(ekf.x)))
    assert np.allclose(ekf.p, ekf.p.T, atol=1e-15)
    assert np.linalg.eigvalsh(ekf.p).min() > 0.0


def test_matching_takes_the_sensors_layout_and_variances() -> None:
    q = 2 * math.pi / 4096
    sensor = SensorSettings(rate_hz=500.0, measure_pitch=True, encoder_position_quantum=q, gyro_std=2e-3,
                            pitch_std=1e-2, wheel_radius_m=0.25)
    s = EkfSettings.matching(sensor)
    assert (s.rate_hz, s.measure_pitch, s.wheel_radius_m) == (500.0, True, 0.25)
    assert s.encoder_position_std == pytest.approx(q / math.sqrt(12))
    assert (s.gyro_std, s.pitch_std) == pytest.approx((2e-3, 1e-2))
    assert len(s.measurement_std()) == len(sensor.channels)
    with pytest.raises(ValueError, match="reading of 6 channels"):
        Ekf(s).update((0.0,) * 5)


@pytest.mark.parametrize(("field", "value", "words"), [
    ("dt", 0.0, "dt"), ("u_max", -1.0, "u_max"), ("x0", (0.0, 0.0, math.nan, 0.0), "x0"),
    ("initial_std", (0.1, 0.1, 0.0, 0.1), "initial_std must be > 0"), ("process_noise", (0.1, -1.0, 0.0, 0.0), "process_noise"),
    ("gyro_std", 0.0, "gyro_std must be finite and > 0"), ("rate_hz", 50.0, "rate_hz"), ("rate_hz", 4000.0, "whole number of plant steps"),
    ("wheel_radius_m", -0.1, "wheel_radius_m"),
])
def test_bad_values_are_refused_with_the_parameter_named(field: str, value: object, words: str) -> None:
    with pytest.raises(ValueError, match=f"fxts_estimator.*{words}"):
        EkfSettings(**{field: value}).validate()  # type: ignore[arg-type]


def test_reading_the_estimators_settings_does_not_load_numba() -> None:
    """The launcher checks every scenario against the estimator's settings: that must not cost it
    numba's import and the kernels' load (about a second), which only a filter pays."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    code = "import sys, fxts_estimator.parameters, fxts_analysis.scenarios; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "False", out.stdout + out.stderr
