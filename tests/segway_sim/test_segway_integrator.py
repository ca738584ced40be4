"""RK4 with the input held per step against a tight adaptive reference, segment by segment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from segway_sim.integrator import rk4_step, simulate
from segway_sim.model import dynamics

DT = 1e-4
X0 = (-1.0, 0.0, 0.1, 0.3)


def _held_inputs(seed: int, total_steps: int) -> list[tuple[int, float]]:
    """Piecewise-constant voltages: ``(steps, u)`` segments of 1-10 ms, |u| <= 25 V."""
    rng = np.random.default_rng(seed)
    segments: list[tuple[int, float]] = []
    left = total_steps
    while left > 0:
        n = min(left, int(rng.integers(10, 101)))
        segments.append((n, float(rng.uniform(-25.0, 25.0))))
        left -= n
    return segments


def _reference(x0: tuple[float, ...], segments: list[tuple[int, float]], method: str) -> np.ndarray:
    """States at every segment end; one solve_ivp call per hold, so the input jumps are exact."""
    x = np.asarray(x0, dtype=float)
    ends = []
    for n, u in segments:
        sol = solve_ivp(
            lambda _t, y, u=u: dynamics(y[0], y[1], y[2], y[3], u),
            (0.0, n * DT),
            x,
            method=method,
            rtol=1e-10,
            atol=1e-12,
        )
        assert sol.success, sol.message
        x = sol.y[:, -1]
        ends.append(x)
    return np.array(ends)


@pytest.mark.parametrize(("seed", "method"), [(1, "DOP853"), (2, "DOP853"), (3, "Radau")])
def test_rk4_matches_solve_ivp_over_one_second(seed: int, method: str) -> None:
    segments = _held_inputs(seed, total_steps=10_000)
    inputs = [u for n, u in segments for _ in range(n)]
    states = simulate(X0, inputs, DT)
    assert states.shape == (10_001, 4)
    ends = np.cumsum([n for n, _ in segments])
    reference = _reference(X0, segments, method)
    err = np.abs(states[ends] - reference).max()
    assert err <= 1e-8, f"max state error {err:.3e} over {len(segments)} holds"
    # The run is not trivial: the open-loop pendulum moves well away from x0.
    assert np.abs(states[-1] - np.asarray(X0)).max() > 0.1


def test_simulate_is_rk4_step_repeated_bit_for_bit() -> None:
    inputs = [3.0, -25.0, 7.5, 0.0]
    x = X0
    expected = [x]
    for u in inputs:
        x = rk4_step(x, u, DT)
        expected.append(x)
    np.testing.assert_array_equal(simulate(X0, inputs, DT), np.array(expected))


def test_simulate_without_inputs_returns_x0() -> None:
    np.testing.assert_array_equal(simulate(X0, [], DT), np.array([X0]))


def test_rk4_is_fourth_order() -> None:
    # Over 0.2 s, halving a coarse dt divides the error by about 2^4 (round-off stays far below).
    def end(steps: int) -> np.ndarray:
        return simulate(X0, [10.0] * steps, 0.2 / steps)[-1]

    fine = end(4_000)
    e1 = np.abs(end(20) - fine).max()
    e2 = np.abs(end(40) - fine).max()
    assert 13.0 < e1 / e2 < 19.0, (e1, e2)
