"""The Segway model against numerical differentiation, the MATLAB linearisation and scipy's ZOH."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from segway_sim import model

# Random states over the whole operating envelope (and beyond: theta up to +-80 degrees).
_RNG = np.random.default_rng(20240611)
_SCALE = np.array([3.0, 2.0, 1.4, 4.0])
STATES = [_RNG.uniform(-1.0, 1.0, 4) * _SCALE for _ in range(40)] + [np.zeros(4)]
INPUTS = list(_RNG.uniform(-25.0, 25.0, len(STATES)))

_H = 1e-6  # central-difference step: truncation ~h^2 = 1e-12, round-off ~eps/h = 1e-10


def _central_jacobian(fn, x: np.ndarray) -> np.ndarray:
    jac = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = _H
        jac[:, j] = (fn(x + e) - fn(x - e)) / (2.0 * _H)
    return jac


@pytest.mark.parametrize("x", STATES, ids=lambda x: np.array2string(x, precision=2))
def test_jacobian_f_matches_central_differences(x: np.ndarray) -> None:
    np.testing.assert_allclose(model.jacobian_f(x), _central_jacobian(model.f, x), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("x", STATES, ids=lambda x: np.array2string(x, precision=2))
def test_jacobian_g_matches_central_differences(x: np.ndarray) -> None:
    jac = model.jacobian_g(x)
    np.testing.assert_allclose(jac, _central_jacobian(model.g, x), rtol=1e-6, atol=1e-8)
    # g depends on theta only.
    assert not jac[:, [0, 1, 3]].any()


@pytest.mark.parametrize(("x", "u"), list(zip(STATES, INPUTS)), ids=[f"s{i}" for i in range(len(STATES))])
def test_control_affine_split_equals_dynamics(x: np.ndarray, u: float) -> None:
    affine = model.f(x) + model.g(x) * u
    np.testing.assert_allclose(affine, model.dynamics(*map(float, x), float(u)), rtol=1e-13, atol=1e-12)


def test_linearization_a_is_matlab_a() -> None:
    a, _ = model.linearization()
    np.testing.assert_allclose(a, model.MATLAB_A, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(model.SegwayModel().linearization()[0], a)


def test_linearization_b_differs_from_matlab_only_in_its_second_entry() -> None:
    _, b = model.linearization()
    assert b.shape == (4,)
    assert b[1] == pytest.approx(12.7 / 23.7, rel=1e-14)
    assert model.MATLAB_B[1] == pytest.approx(12.8 / 23.7, rel=1e-14)
    differs = ~np.isclose(b, model.MATLAB_B, rtol=1e-12, atol=1e-15)
    assert differs.tolist() == [False, True, False, False]


def test_linearization_has_exactly_one_unstable_eigenvalue_near_2_82() -> None:
    a, _ = model.linearization()
    eig = np.linalg.eigvals(a)
    unstable = eig[eig.real > 1e-9]
    assert len(unstable) == 1
    assert unstable[0].real == pytest.approx(2.82, abs=1e-2)
    assert abs(unstable[0].imag) < 1e-12


def test_linearization_away_from_origin_adds_dg_dx_times_u() -> None:
    x, u = np.array([0.3, -0.2, 0.25, 0.7]), 4.0
    a, b = model.linearization(x, u)
    np.testing.assert_allclose(a, model.jacobian_f(x) + model.jacobian_g(x) * u)
    np.testing.assert_array_equal(b, model.g(x))


@pytest.mark.parametrize("period_s", [1e-4, 1e-3, 0.01, 0.05, 0.1, 0.5])
def test_zoh_matches_expm_and_quadrature(period_s: float) -> None:
    a, b = model.linearization()
    abar, bbar = model.zoh(a, b, period_s)
    np.testing.assert_allclose(abar, scipy.linalg.expm(a * period_s), rtol=1e-12, atol=1e-14)
    integral, _ = scipy.integrate.quad_vec(
        lambda s: scipy.linalg.expm(a * s) @ b, 0.0, period_s, epsabs=1e-15, epsrel=1e-12
    )
    assert bbar.shape == b.shape
    np.testing.assert_allclose(bbar, integral, rtol=1e-9, atol=1e-14)


def test_zoh_keeps_a_column_input_a_column() -> None:
    a, b = model.linearization()
    _, bbar_col = model.zoh(a, b.reshape(4, 1), 0.05)
    assert bbar_col.shape == (4, 1)
    np.testing.assert_array_equal(bbar_col[:, 0], model.zoh(a, b, 0.05)[1])


@pytest.mark.parametrize("period_s", [0.0, -0.01, math.nan, math.inf, -math.inf])
def test_zoh_rejects_bad_period(period_s: float) -> None:
    a, b = model.linearization()
    with pytest.raises(ValueError, match="period_s"):
        model.zoh(a, b, period_s)


_R3 = math.sqrt(3.0)
# x' at non-zero states, worked out by hand from the published equations (docs/method.md section 4),
# with cos/sin of 0, pi/2 and pi/3 taken exactly; each line is the arithmetic, not a printed result.
HAND = [
    # theta = 0: c = 1, s = 0, omega^2 = 4
    ((2.0, 1.0, 0.0, 2.0), 3.0,
     (1.0,
      (1.0 * (-1.8 * 3 + 11.5 * 1.0 + 0.0) - 10.9 * 3 + 68.4 * 1.0 - 0.0) / (1.0 - 24.7),  # = -41.8 / 23.7
      2.0,
      ((9.3 * 3 - 58.8 * 1.0) * 1.0 + 38.6 * 3 - 234.5 * 1.0 - 0.0) / (1.0 - 24.7)),  # = 149.6 / 23.7
     (-41.8 / 23.7, 149.6 / 23.7)),
    # theta = pi/2: c = 0, s = 1, omega^2 = 4
    ((0.0, 0.5, math.pi / 2, 2.0), -4.0,
     (0.5,
      (0.0 - 10.9 * -4.0 + 68.4 * 0.5 - 1.2 * 4.0 * 1.0) / (0.0 - 24.7),  # = -73.0 / 24.7
      2.0,
      (0.0 + 38.6 * -4.0 - 234.5 * 0.5 - 1.0 * (208.3 + 0.0)) / (0.0 - 24.7)),  # = 479.95 / 24.7
     (-73.0 / 24.7, 479.95 / 24.7)),
    # theta = pi/3: c = 1/2, s = sqrt(3)/2, omega^2 = 1
    ((-1.0, -0.2, math.pi / 3, 1.0), 10.0,
     (-0.2,
      (-132.83 + 1.85 * _R3) / (0.5 - 24.7),  # 0.5 (-18 - 2.3 + 4.9 sqrt3) - 109 - 13.68 - 0.6 sqrt3
      1.0,
      (485.28 - 104.4 * _R3) / (0.25 - 24.7)),  # 0.5 (93 + 11.76) + 386 + 46.9 - (sqrt3/2) 208.8
     ((132.83 - 1.85 * _R3) / 24.2, (104.4 * _R3 - 485.28) / 24.45)),
]


@pytest.mark.parametrize(("x", "u", "expected", "simplified"), HAND, ids=["theta0", "theta_pi2", "theta_pi3"])
def test_dynamics_at_non_zero_states_equal_values_worked_out_by_hand(x, u, expected, simplified) -> None:
    assert (expected[1], expected[3]) == pytest.approx(simplified, rel=1e-14)  # the two hand steps agree
    np.testing.assert_allclose(model.dynamics(*x, u), expected, rtol=1e-12, atol=1e-13)
    xa = np.array(x)
    np.testing.assert_allclose(model.f(xa) + model.g(xa) * u, expected, rtol=1e-12, atol=1e-13)


def test_input_gain_at_pi_over_3_worked_out_by_hand() -> None:
    """g(x) = d x'/du: (0, (-1.8 c - 10.9)/(c - 24.7), 0, (9.3 c + 38.6)/(c^2 - 24.7)) at c = 1/2."""
    g = model.g(np.array([0.3, -0.7, math.pi / 3, 2.0]))
    np.testing.assert_allclose(g, [0.0, 11.8 / 24.2, 0.0, -43.25 / 24.45], rtol=1e-12, atol=1e-15)
