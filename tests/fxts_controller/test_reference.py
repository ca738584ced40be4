"""The moving reference z(t) (fxts_controller.reference) and the barrier on it (reference="moving")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from fxts_controller.controller import ControllerSettings, LowLevelController
from fxts_controller.errors import ConfigError
from fxts_controller.reference import ReferenceFlow
from fxts_controller.status import BAD_INPUT, SOLVED
from segway_sim.model import linearization


def _expm_reference(a: np.ndarray, b: np.ndarray, z0: np.ndarray, u: float, t: float) -> np.ndarray:
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = scipy.linalg.expm(aug * t)
    return e[:n, :n] @ z0 + e[:n, n] * u


@pytest.mark.parametrize("which", ["segway", "oscillator", "random"])
def test_flow_matches_the_matrix_exponential(which: str) -> None:
    rng = np.random.default_rng(3)
    if which == "segway":
        a, b = linearization()
    elif which == "oscillator":  # complex modes and a zero eigenvalue
        a = np.array([[0.0, 1.0, 0.0], [-4.0, -0.4, 0.0], [1.0, 0.0, 0.0]])
        b = np.array([0.0, 1.0, 0.0])
    else:
        a = rng.normal(size=(5, 5))
        b = rng.normal(size=5)
    flow = ReferenceFlow(a, b)
    for t in (0.0, 1e-4, 0.1, 0.25, 1.0):
        z0 = rng.normal(size=a.shape[0])
        u = float(rng.normal())
        z, zdot = flow.at(list(z0), u, t)
        want = _expm_reference(a, b, z0, u, t)
        np.testing.assert_allclose(z, want, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(zdot, a @ want + b * u, rtol=1e-10, atol=1e-12)


def test_flow_refuses_a_defective_matrix() -> None:
    with pytest.raises(ConfigError, match="diagonalisable"):
        ReferenceFlow(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0]))


def test_moving_barrier_measures_the_error_to_z_t() -> None:
    """h = c^2/2 - e'We/2 with e = x - z(t); at t = T, z(T) = z_target and h is the target barrier's."""
    a, b = linearization()
    flow = ReferenceFlow(a, b)
    moving = LowLevelController(ControllerSettings(reference="moving"))
    target = LowLevelController(ControllerSettings())
    z_reset = (-1.0, 0.0, 0.1, 0.3)
    u_m = -0.72
    z_end, _ = flow.at(z_reset, u_m, 0.2)
    x = (-1.001, 0.002, 0.099, 0.31)
    w = ControllerSettings().barrier_weights
    for t in (0.0, 0.05, 0.2):
        z, _ = flow.at(z_reset, u_m, t)
        res = moving.step(x, z_end, u_m, z_reset, t)
        assert res.status == SOLVED
        assert res.h == pytest.approx(0.5 * 0.005**2 - 0.5 * sum(wi * (xi - zi) ** 2 for wi, xi, zi in zip(w, x, z)),
                                      rel=1e-12, abs=1e-15)
    assert moving.step(x, z_end, u_m, z_reset, 0.2).h == pytest.approx(target.step(x, z_end, u_m).h, rel=1e-9)
    # Without the reset (the node's stale-reference case) the moving controller is the target one.
    assert moving.step(x, z_end, u_m)[:6] == target.step(x, z_end, u_m)[:6]
    # The reference is ignored by the target barrier.
    assert target.step(x, z_end, u_m, z_reset, 0.05)[:6] == target.step(x, z_end, u_m)[:6]


@pytest.mark.parametrize("z_reset", [(math.nan, 0.0, 0.0, 0.0), (0.0, 0.0, math.inf, 0.0), (0.0, 0.0, 0.0)])
def test_moving_barrier_with_a_bad_reset_is_bad_input(z_reset: tuple) -> None:
    res = LowLevelController(ControllerSettings(reference="moving")).step((0.0, 0.0, 0.0, 0.0), (0.0,) * 4, 1.0, z_reset, 0.1)
    assert res.status == BAD_INPUT and abs(res.u) <= 25.0


def test_moving_reference_settings_are_validated() -> None:
    with pytest.raises(ConfigError, match="controller.reference"):
        LowLevelController(ControllerSettings(reference="ahead"))

    class NoLinearisation:
        n_states = 1

        def f(self, x: np.ndarray) -> np.ndarray:
            return np.array([0.0])

        def g(self, x: np.ndarray) -> np.ndarray:
            return np.array([1.0])

    with pytest.raises(ConfigError, match="linearization"):
        LowLevelController(ControllerSettings(reference="moving", barrier_weights=(1.0,)), model=NoLinearisation())
