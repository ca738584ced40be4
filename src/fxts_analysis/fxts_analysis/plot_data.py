"""What the figures show of a run: the run with its labels (:class:`Shown`), its targets and
boundary states (shared by :mod:`fxts_analysis.plots` and :mod:`fxts_analysis.plots_states`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fxts_analysis.scenarios import Numbers
from fxts_analysis.summary import NS_PER_S, Run

__all__ = ["Shown", "boundary_state", "targets"]


@dataclass
class Shown:
    """One run as the figures show it: its data, its summary, a label and a colour."""

    run: Run
    numbers: Numbers
    summary: dict[str, Any]
    label: str = ""
    color: str = "tab:blue"


def targets(run: Run, numbers: Numbers) -> list[tuple[int, float, np.ndarray]]:
    """``(i, iT, z_i)`` for every period whose target is known (z_i from the plan made at (i-1)T)."""
    last_t = run.state_t_ns[-1] / NS_PER_S if run.state_t_ns.size else 0.0
    out = []
    for period, ref in sorted(run.references.items()):
        i = period + 1
        t = i * numbers.period_s
        if t <= last_t + 1e-12:
            out.append((i, t, np.array(ref["z_target"])))
    return out


def boundary_state(run: Run, numbers: Numbers, i: int) -> np.ndarray | None:
    """``x(iT)``, the recorded state at the boundary step (None when it is not in the run)."""
    hit = np.nonzero(run.state_t_ns == round(i * numbers.period_s * NS_PER_S))[0]
    return run.x[hit[0]] if hit.size else None
