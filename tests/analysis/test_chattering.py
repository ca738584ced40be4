"""The chattering measure (fxts_analysis.chattering) on signals whose counts are known by hand."""

from __future__ import annotations

import numpy as np
import pytest
from fxts_analysis.chattering import chattering


def test_counts_sign_changes_and_total_variation_per_period() -> None:
    m = chattering(u_l=[1.0, -1.0, 0.0, 2.0, -2.0, 3.0, 5.0], u=[1.0, 2.0, 3.0, 4.0, 1.0, 6.0, 9.0], steps_per_period=3)
    # Period 1: 1 -> -1 (the 0 is skipped); period 2: 2 -> -2 -> 3. The trailing step is no whole period.
    assert m.sign_changes == (1, 2)
    assert m.total_variation == (2.0, 8.0)
    assert (m.max_sign_changes, m.max_total_variation) == (2, 8.0)


def test_a_constant_or_smooth_input_does_not_count_and_alternation_counts_every_step() -> None:
    n = 100
    smooth = np.sin(np.linspace(0.0, np.pi, 2 * n))  # one sign, a smooth profile
    m = chattering(u_l=smooth, u=smooth, steps_per_period=n)
    assert m.sign_changes == (0, 0)
    assert m.max_total_variation == pytest.approx(1.0, abs=1e-3)
    alt = np.tile([25.0, -25.0], n)
    m = chattering(u_l=alt, u=alt, steps_per_period=n)
    assert m.sign_changes == (n - 1, n - 1)
    assert m.total_variation == (50.0 * (n - 1), 50.0 * (n - 1))


@pytest.mark.parametrize(("u_l", "u", "n"), [([1.0], [1.0, 2.0], 1), ([[1.0]], [[1.0]], 1), ([1.0], [1.0], 0)])
def test_rejects_bad_input(u_l: list, u: list, n: int) -> None:
    with pytest.raises(ValueError):
        chattering(u_l=u_l, u=u, steps_per_period=n)
