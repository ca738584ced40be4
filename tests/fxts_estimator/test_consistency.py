"""The EKF in the closed loop of scenario 1 (ROS-free): it converges without noise, it is consistent with it.

The controller and the planner answer the estimate (:func:`fxts_analysis.estimated_loop.run_estimated_loop`),
so a filter that diverged would also take the Segway away from its plan.
"""

from __future__ import annotations

import math

import numpy as np
from fxts_analysis.estimated_loop import run_estimated_loop
from fxts_analysis.sweep import loop_settings
from fxts_estimator.ekf import EkfSettings
from scipy.stats import chi2
from segway_sim.sensor import SensorSettings

NOISY = SensorSettings(rate_hz=1000.0, seed=3, encoder_position_std=1e-3, encoder_position_quantum=2 * math.pi / 16384,
                       encoder_velocity_std=1e-3, gyro_std=1e-3)
"""1 mrad (mrad/s) of Gaussian noise on every channel (the earlier ROS 1 graph's level) and a 14-bit encoder."""
BOUND = chi2.ppf(0.9973, 4)
"""The 3-sigma probability (99.73 %) of a chi-square with 4 degrees of freedom: about 16.25."""


def test_without_noise_the_estimate_converges_to_the_true_state() -> None:
    ls = loop_settings("paper1", duration_s=1.0)
    x0 = np.array(ls.plant.x0)
    wrong = tuple(x0 + np.array([0.02, -0.03, 0.02, -0.05]))
    # No noise in the plant: none in the filter's model either (a process noise would keep weighing the
    # model against readings that are exact, and the pitch, not measured, would converge far slower).
    est = EkfSettings(x0=wrong, initial_std=(0.05, 0.05, 0.05, 0.1), process_noise=(0.0, 0.0, 0.0, 0.0))
    r = run_estimated_loop(ls, SensorSettings(rate_hz=1000.0), est)
    err = np.abs(r.x - r.xhat).max(axis=1)
    assert err[0] > 0.01  # one reading (step 0) corrects part of it
    assert err[len(err) // 2 :].max() < 1e-6
    assert err[-1] < 1e-7
    assert all(p.feasible for p in r.plans)


def test_on_a_noisy_run_the_normalised_error_stays_within_its_3_sigma_bound() -> None:
    ls = loop_settings("paper1", duration_s=2.0)
    x0 = np.array(ls.plant.x0)
    initial_std = (0.01, 0.01, 0.01, 0.01)
    guess = tuple(x0 + np.array([0.01, -0.01, 0.005, 0.01]))  # about one standard deviation off
    r = run_estimated_loop(ls, NOISY, EkfSettings.matching(NOISY, x0=guess, initial_std=initial_std))
    nees = r.nees()
    within = float(np.mean(nees <= BOUND))
    assert within >= 0.99, f"NEES within {BOUND:.2f} on {within:.2%} of the steps"
    # Consistent, not merely timid: the errors are small and the filter is not vastly over-cautious.
    err = r.x - r.xhat
    assert np.sqrt(np.mean(err[1000:] ** 2, axis=0)).max() < 2e-3
    assert float(np.mean(nees[1000:])) > 0.5
    assert all(p.feasible for p in r.plans)
    assert int(r.measured.sum()) == 2001  # one reading per millisecond, step 0 included
