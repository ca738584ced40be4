"""A chattering measure of a sampled input signal, per planner period (ROS-free).

Two numbers per period ``[(i-1)T, iT)``, both zero for an input that is constant over the period:

* ``sign_changes``: how often the low level's correction ``u_l`` changes sign between
  consecutive steps (exact zeros skipped). A smooth correction changes sign at most a few
  times per period; a chattering one alternates every step or every few steps.
* ``total_variation``: ``sum_k |u_{k+1} - u_k|`` of the applied input ``u`` over the period (V).
  It weighs each switch by its size: a smooth profile has about ``max u - min u``; a switch
  between +-25 V at 10 kHz adds 50 V per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Chattering", "chattering"]


@dataclass(frozen=True)
class Chattering:
    """Per-period chattering measure of a run (index ``i - 1`` is period ``i``)."""

    sign_changes: tuple[int, ...]
    """Sign changes of ``u_l`` between consecutive steps, per period."""
    total_variation: tuple[float, ...]
    """Total variation of ``u`` within each period (V)."""

    @property
    def max_sign_changes(self) -> int:
        """The largest per-period count (0 for a run without a whole period)."""
        return max(self.sign_changes, default=0)

    @property
    def max_total_variation(self) -> float:
        """The largest per-period total variation (V)."""
        return max(self.total_variation, default=0.0)


def chattering(*, u_l: npt.ArrayLike, u: npt.ArrayLike, steps_per_period: int) -> Chattering:
    """The measure of the module docstring over every whole period of ``u_l`` and ``u``.

    Args:
        u_l: the low level's correction per step (V).
        u: the applied input per step (V), same length.
        steps_per_period: ``T / dt`` (>= 1).
    """
    ul = np.asarray(u_l, dtype=float)
    ua = np.asarray(u, dtype=float)
    if ul.shape != ua.shape or ul.ndim != 1:
        msg = f"u_l and u must be 1-D and of the same length, got {ul.shape} and {ua.shape}"
        raise ValueError(msg)
    if isinstance(steps_per_period, bool) or not isinstance(steps_per_period, int) or steps_per_period < 1:
        msg = f"steps_per_period must be an integer >= 1, got {steps_per_period!r}"
        raise ValueError(msg)
    n = steps_per_period
    changes: list[int] = []
    variation: list[float] = []
    for i in range(len(ul) // n):
        seg = ul[i * n : (i + 1) * n]
        signs = np.sign(seg[seg != 0.0])
        changes.append(int(np.count_nonzero(signs[1:] != signs[:-1])))
        variation.append(float(np.sum(np.abs(np.diff(ua[i * n : (i + 1) * n])))))
    return Chattering(tuple(changes), tuple(variation))
