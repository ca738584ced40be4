"""The plant's realism (segway_sim.plant, segway_sim.realism): input delay, model mismatch, a bounded
disturbance; each off by default and bit-identical to the nominal plant when off, deterministic by seed,
and refused with a clear message when its value makes no sense."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.period_stats import numbers_of_loop
from fxts_analysis.sweep import loop_settings
from fxts_kernels import segway
from segway_sim.plant import Plant
from segway_sim.realism import COEFF_NAMES, MISMATCH, Disturbance
from segway_sim.settings import PlantSettings

DT = 1e-4
SINE = [20.0 * math.sin(k / 37.0) + 30.0 * (k % 50 == 0) for k in range(2000)]


def _drive(plant: Plant, inputs: list[float]) -> tuple[np.ndarray, np.ndarray]:
    xs, applied = [plant.x], []
    for u in inputs:
        xs.append(plant.step(u))
        applied.append(plant.u_applied)
    return np.array(xs), np.array(applied)


# -- input delay -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("d", [1, 5, 40])
def test_a_delay_of_d_steps_shifts_the_applied_input_by_exactly_d_steps(d: int) -> None:
    delayed = Plant(PlantSettings(input_delay_s=d * DT).validate(), compiled=False)
    xs, applied = _drive(delayed, SINE)
    clipped = np.clip(SINE, -25.0, 25.0)
    assert np.array_equal(applied[:d], np.zeros(d))  # before d commands have come: 0 V
    assert np.array_equal(applied[d:], clipped[:-d])
    # The trajectory is the nominal plant's under the shifted inputs, bit for bit.
    nominal = Plant(PlantSettings(), compiled=False)
    xs_nominal, _ = _drive(nominal, [0.0] * d + SINE[:-d])
    assert np.array_equal(xs, xs_nominal)


def test_in_the_closed_loop_the_delayed_command_is_the_one_applied() -> None:
    d = 5
    res = run_closed_loop(loop_settings("paper1", duration_s=0.2, plant={"input_delay_s": d * DT}))
    assert np.array_equal(res.u_applied[:d], np.zeros(d))
    assert np.array_equal(res.u_applied[d:], res.u[:-d])
    nominal = run_closed_loop(loop_settings("paper1", duration_s=0.2))
    assert np.array_equal(nominal.u_applied, nominal.u)
    assert not np.array_equal(res.x, nominal.x)


def test_reset_drops_the_commands_in_flight() -> None:
    plant = Plant(PlantSettings(input_delay_s=3 * DT).validate(), compiled=False)
    _drive(plant, [5.0] * 10)
    plant.reset()
    _, applied = _drive(plant, [7.0] * 5)
    assert list(applied) == [0.0, 0.0, 0.0, 7.0, 7.0]


# -- model mismatch --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_the_true_model_kernel_with_nominal_coefficients_is_the_nominal_kernel_bit_for_bit(compiled: bool) -> None:
    plant = Plant(PlantSettings(), compiled=compiled)
    x = (-1.0, 0.0, 0.1, 0.3)
    for u in SINE:
        u = max(-25.0, min(25.0, u))
        a = plant._rk4(x, u, DT)  # noqa: SLF001 - the two kernels the plant chooses between
        b = plant._rk4_true(x, u, DT, segway.NOMINAL_COEFFS, 0.0, 0.0)  # noqa: SLF001
        assert [v.hex() for v in a] == [v.hex() for v in b]
        x = a


def test_factors_of_one_are_the_nominal_plant_bit_for_bit() -> None:
    ones = {f"mismatch_{n}": 1.0 for n in MISMATCH}
    settings = loop_settings("paper1", duration_s=0.2, plant=ones)
    assert not settings.plant.realistic
    a = run_closed_loop(settings, compiled=False)
    b = run_closed_loop(loop_settings("paper1", duration_s=0.2), compiled=False)
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.u, b.u)


@pytest.mark.parametrize("name", list(MISMATCH))
def test_each_mismatch_factor_scales_its_coefficients_and_changes_the_trajectory(name: str) -> None:
    settings = loop_settings("paper1", duration_s=0.2, plant={f"mismatch_{name}": 1.2})
    res = run_closed_loop(settings)
    nominal = run_closed_loop(loop_settings("paper1", duration_s=0.2))
    assert np.max(np.abs(res.x - nominal.x)) > 1e-6
    # The planner and controller kept the nominal model: their first plan is the same.
    assert np.array_equal(res.plans[0].z_target, nominal.plans[0].z_target)
    plant = numbers_of_loop(settings).plant
    assert plant is not None and plant["mismatch"][name] == 1.2
    for i, key in enumerate(COEFF_NAMES):
        want = segway.NOMINAL_COEFFS[i] * (1.2 if i in MISMATCH[name] else 1.0)
        assert plant["coefficients"][key] == want
        assert plant["nominal_coefficients"][key] == segway.NOMINAL_COEFFS[i]


def test_the_gravity_factor_scales_the_falling_acceleration() -> None:
    """At rest with no input the pitch acceleration is gravity's alone: the factor scales it exactly."""
    kc = Plant(PlantSettings(mismatch_gravity=1.3).validate(), compiled=False).coefficients
    for theta in (-0.4, -0.05, 0.1, 0.3):
        nominal = segway.dynamics(0.0, 0.0, theta, 0.0, 0.0)
        true = segway.dynamics_true(0.0, 0.0, theta, 0.0, 0.0, kc, 0.0, 0.0)
        assert true[3] == pytest.approx(1.3 * nominal[3], rel=1e-12)
        assert true[1] == pytest.approx(1.3 * nominal[1], rel=1e-12)


# -- disturbance -----------------------------------------------------------------------------------------------
def _noise(seed: int, bound=(0.5, 2.0), hold_s: float = 1e-3) -> Disturbance:
    return Disturbance(kind="noise", bound=bound, value=(0.0, 0.0), steps=(), hold_s=hold_s, seed=seed, dt=DT)


def test_noise_stays_within_its_bound_fills_it_and_is_held_for_its_hold_time() -> None:
    dist = _noise(3)
    values = np.array([dist.at(k) for k in range(200_000)])  # 2 000 values, across blocks of the generator
    assert np.all(np.abs(values[:, 0]) <= 0.5)
    assert np.all(np.abs(values[:, 1]) <= 2.0)
    assert np.max(np.abs(values[:, 0])) > 0.49 and np.max(np.abs(values[:, 1])) > 1.96
    assert abs(np.mean(values[:, 1])) < 0.1  # zero mean: uniform in [-bound, bound]
    held = values.reshape(-1, 10, 2)  # hold 1e-3 s = 10 steps
    assert np.all(held == held[:, :1, :])
    assert np.count_nonzero(np.diff(held[:, 0, 0])) > 1900


def test_a_seed_reproduces_the_disturbance_and_the_trajectory_bit_for_bit() -> None:
    a, b, other = _noise(11), _noise(11), _noise(12)
    ks = list(range(0, 100_000, 7))
    assert [a.at(k) for k in ks] == [b.at(k) for k in ks]
    assert [a.at(k) for k in ks] != [other.at(k) for k in ks]
    # Any step's value is known without the steps before it (the node may be reset or repositioned).
    assert [_noise(11).at(k) for k in reversed(ks[:50])] == [a.at(k) for k in reversed(ks[:50])]
    plant = {"disturbance": "noise", "disturbance_bound": [0.5, 2.0], "disturbance_seed": 11}
    runs = [run_closed_loop(loop_settings("paper1", duration_s=0.2, plant=plant)) for _ in range(2)]
    assert np.array_equal(runs[0].x, runs[1].x)
    nominal = run_closed_loop(loop_settings("paper1", duration_s=0.2))
    assert not np.array_equal(runs[0].x, nominal.x)


def test_a_constant_disturbance_adds_its_accelerations_exactly() -> None:
    s = PlantSettings(disturbance="constant", disturbance_bound=(1.0, 3.0), disturbance_value=(-0.5, 2.5)).validate()
    plant = Plant(s, compiled=False)
    x = (0.2, -0.1, 0.05, 0.4)
    free = segway.dynamics(*x, 4.0)
    pushed = segway.dynamics_true(*x, 4.0, plant.coefficients, *plant.disturbance.at(123))
    assert pushed == (free[0], free[1] - 0.5, free[2], free[3] + 2.5)


def test_steps_switch_at_their_times_and_are_zero_before_the_first() -> None:
    dist = Disturbance(kind="steps", bound=(1.0, 1.0), value=(0.0, 0.0), steps=(0.01, 0.3, 0.0, 0.025, -1.0, 0.5),
                       hold_s=0.01, seed=0, dt=DT)
    assert dist.at(0) == dist.at(99) == (0.0, 0.0)
    assert dist.at(100) == dist.at(249) == (0.3, 0.0)
    assert dist.at(250) == dist.at(10**6) == (-1.0, 0.5)


# -- the compiled loop -----------------------------------------------------------------------------------------
REALISMS = {
    "delay": {"input_delay_s": 7 * DT},
    "mismatch": {"mismatch_gravity": 1.1, "mismatch_damping": 0.9},
    "noise": {"disturbance": "noise", "disturbance_bound": [0.5, 2.0], "disturbance_seed": 3},
    "steps": {"disturbance": "steps", "disturbance_bound": [1.0, 1.0], "disturbance_steps": [0.05, 0.5, -0.5]},
    "all": {"input_delay_s": 3 * DT, "mismatch_input_gain": 0.9, "disturbance": "constant",
            "disturbance_bound": [0.2, 0.2], "disturbance_value": [0.1, -0.2]},
}


@pytest.mark.parametrize("scenario", ["paper1", "robust1"])
@pytest.mark.parametrize("name", list(REALISMS))
def test_the_compiled_loop_runs_the_realism_bit_for_bit_as_the_python_loop(scenario: str, name: str) -> None:
    """One kernel call a period (the delay's commands in flight handed over between periods) against the
    plant object step by step, on the period's end point (paper1) and on the moving reference (robust1)."""
    settings = loop_settings(scenario, duration_s=0.4, plant=REALISMS[name])
    assert settings.plant.realistic
    fast, slow = run_closed_loop(settings, compiled=True), run_closed_loop(settings, compiled=False)
    for key in ("x", "u", "u_applied", "u_l", "h", "slack", "qp_status"):
        assert np.array_equal(getattr(fast, key), getattr(slow, key)), key
    nominal = run_closed_loop(loop_settings(scenario, duration_s=0.4), compiled=True)
    assert not np.array_equal(fast.x, nominal.x)


# -- refused values --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"input_delay_s": 1.5e-4}, "input_delay_s must be a whole number of steps of dt = 0.0001 s (got 0.00015 s, 1.5 steps)"),
        ({"input_delay_s": -1e-4}, "input_delay_s must be >= 0 s"),
        ({"input_delay_s": math.nan}, "input_delay_s must be finite"),
        ({"input_delay_s": math.inf}, "input_delay_s must be finite"),
        ({"mismatch_gravity": 0.0}, "mismatch_gravity must be a factor in [0.1, 10.0]"),
        ({"mismatch_inertia": math.nan}, "mismatch_inertia must be a factor"),
        ({"mismatch_damping": -1.0}, "mismatch_damping must be a factor"),
        ({"disturbance": "wind"}, "disturbance must be one of none, constant, steps, noise"),
        ({"disturbance": "noise"}, "disturbance is noise but disturbance_bound is [0, 0]"),
        ({"disturbance": "constant", "disturbance_value": (0.2, 0.0)}, "exceeds disturbance_bound"),
        ({"disturbance": "steps", "disturbance_bound": (1.0, 1.0), "disturbance_steps": (0.0, 2.0, 0.0)},
         "exceeds disturbance_bound"),
        ({"disturbance": "steps"}, "disturbance_steps is empty"),
        ({"disturbance_steps": (0.0, 0.1)}, "disturbance_steps must be finite triples"),
        ({"disturbance_steps": (0.2, 0.0, 0.0, 0.1, 0.0, 0.0)}, "times must be >= 0 s and increasing"),
        ({"disturbance_bound": (-1.0, 0.0)}, "disturbance_bound must be >= 0"),
        ({"disturbance_bound": (math.nan, 0.0)}, "disturbance_bound must be 2 finite numbers"),
        ({"disturbance": "noise", "disturbance_bound": (1.0, 1.0), "disturbance_hold_s": 1.5e-4},
         "disturbance_hold_s must be a whole number"),
        ({"disturbance_hold_s": 0.0}, "disturbance_hold_s must be a whole number"),
        ({"disturbance_seed": -1}, "disturbance_seed must be an integer >= 0"),
    ],
)
def test_bad_values_are_refused_naming_the_parameter(fields: dict, message: str) -> None:
    with pytest.raises(ValueError, match="^segway_sim\\.") as err:
        PlantSettings(**fields).validate()
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_everything_is_off_by_default() -> None:
    s = PlantSettings()
    assert not s.realistic
    assert not Plant(s, compiled=False).realistic
