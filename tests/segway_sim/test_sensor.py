"""The sensor model: what it measures, its noise statistics, its quantisation, its rate, its seed, its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from segway_sim.model import linearization
from segway_sim.sensor import CHANNELS, SensorModel, SensorSettings, measurement_matrix

X = (0.3, -0.2, 0.05, 0.4)


def test_the_ideal_sensor_reads_the_wheels_relative_to_the_body_and_the_gyro() -> None:
    s = SensorSettings(wheel_radius_m=0.2, measure_pitch=True)
    y = SensorModel(s).measure(X)
    p, v, th, om = X
    assert s.channels == CHANNELS
    assert y == pytest.approx((p / 0.2 - th, p / 0.2 - th, v / 0.2 - om, v / 0.2 - om, om, th), abs=1e-15)
    assert len(SensorModel(SensorSettings()).measure(X)) == 5  # no pitch channel by default


def test_without_the_pitch_the_state_is_still_observable() -> None:
    a, _ = linearization()
    h = measurement_matrix(wheel_radius_m=0.195, measure_pitch=False)
    obs = np.vstack([h @ np.linalg.matrix_power(a, i) for i in range(4)])
    assert np.linalg.matrix_rank(obs) == 4


def test_noise_has_the_stated_mean_and_standard_deviation() -> None:
    s = SensorSettings(encoder_velocity_std=0.01, encoder_velocity_bias=0.003, gyro_std=0.02, gyro_bias=-0.001)
    model = SensorModel(s)
    ideal = np.array(model.ideal(X))
    err = np.array([model.measure(X) for _ in range(20_000)]) - ideal
    # 20 000 samples: the mean is within 5 standard errors, the deviation within 3 %.
    for ch, (bias, std) in {2: (0.003, 0.01), 3: (0.003, 0.01), 4: (-0.001, 0.02)}.items():
        assert abs(err[:, ch].mean() - bias) < 5 * std / math.sqrt(len(err))
        assert err[:, ch].std() == pytest.approx(std, rel=0.03)
    assert np.all(err[:, :2] == 0.0)  # the encoder angles have no error here
    assert abs(np.corrcoef(err[:, 2], err[:, 3])[0, 1]) < 0.05  # left and right: independent noise


def test_quantisation_rounds_to_the_resolution() -> None:
    q = 2 * math.pi / 4096
    s = SensorSettings(encoder_position_quantum=q, gyro_quantum=0.01)
    y = SensorModel(s).measure(X)
    ideal = SensorModel(SensorSettings()).measure(X)
    for ch in (0, 1):
        assert y[ch] / q == pytest.approx(round(y[ch] / q), abs=1e-9)
        assert abs(y[ch] - ideal[ch]) <= q / 2
    assert y[4] == pytest.approx(0.4)
    assert SensorSettings(encoder_position_quantum=q).variances()[0] == pytest.approx(q * q / 12)


def test_the_same_seed_gives_the_same_readings_bit_for_bit() -> None:
    s = SensorSettings(seed=7, encoder_position_std=1e-3, gyro_std=1e-3, encoder_velocity_std=1e-3)
    assert _run(s) == _run(s)
    assert _run(s) != _run(SensorSettings(seed=8, encoder_position_std=1e-3, gyro_std=1e-3))


def _run(s: SensorSettings) -> list[tuple[float, ...]]:
    model = SensorModel(s)
    return [model.measure(X) for _ in range(100)]


@pytest.mark.parametrize(("rate", "dt", "ok"), [(1000.0, 1e-4, True), (10_000.0, 1e-4, True), (100.0, 1e-4, True),
                                                (4000.0, 1e-4, False), (2500.0, 1e-4, True), (1000.0, 3e-3, False)])
def test_the_period_must_be_a_whole_number_of_plant_steps(rate: float, dt: float, ok: bool) -> None:
    s = SensorSettings(rate_hz=rate).validate()
    if ok:
        s.check_step(dt)
        assert s.period_ns == round(1e9 / rate)
    else:
        with pytest.raises(ValueError, match="whole number of plant steps"):
            s.check_step(dt)


@pytest.mark.parametrize(("field", "value", "words"), [
    ("rate_hz", 50.0, "between 100 and 10000"), ("rate_hz", 20_000.0, "between 100 and 10000"),
    ("rate_hz", math.nan, "rate_hz"), ("seed", -1, "seed"), ("seed", 1.5, "seed"),
    ("wheel_radius_m", 0.0, "wheel_radius_m"), ("gyro_std", -1e-3, "gyro_std"),
    ("encoder_position_quantum", math.inf, "encoder_position_quantum"), ("pitch_bias", math.nan, "pitch_bias"),
])
def test_bad_values_are_refused_with_the_parameter_named(field: str, value: object, words: str) -> None:
    with pytest.raises(ValueError, match=f"segway_sensor.*{words}"):
        SensorSettings(**{field: value}).validate()  # type: ignore[arg-type]
