"""The states over time and the per-period return condition, as a control engineer reads them.

``states_figure``: p, ṗ, θ, θ̇ against t with the bounds of ``X_T``, the planning instants ``iT``
(dashed), ``x(iT)`` (dots) and the targets ``z_i`` (crosses). ``periods_axis``: the ratio
``||x(iT) − z_i|| / c`` of each completed period against the line 1 (periodic safety asks every
period to end at or below it), as the verdict computed it: the values are the summary's own
``periods[].dist_to_target`` (:func:`fxts_analysis.summary.summarize`), not recomputed here.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from fxts_analysis.plot_data import Shown, boundary_state, targets
from fxts_analysis.summary import NS_PER_S

STATES = (("p [m]", 0), ("ṗ [m/s]", 1), ("θ [rad]", 2), ("θ̇ [rad/s]", 3))
MAX_POINTS = 6000


def states_figure(shown: list[Shown], head: str) -> Any:
    """A figure of the four states over time (one row each, shared t axis)."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    numbers = shown[0].numbers
    for s in shown:
        run = s.run
        if not run.x.size:
            continue
        k = max(1, len(run.x) // MAX_POINTS)
        t = run.state_t_ns[::k] / NS_PER_S
        planned = targets(run, s.numbers)
        instants = [(i, ti, boundary_state(run, s.numbers, i), z) for i, ti, z in planned]
        instants = [(i, ti, x, z) for i, ti, x, z in instants if x is not None]
        for ax, (name, j) in zip(axes, STATES):
            ax.plot(t, run.x[::k, j], lw=1.1, color=s.color, label=f"x(t) {s.label}".strip())
            if instants:
                ax.plot([ti for _i, ti, _x, _z in instants], [x[j] for _i, _ti, x, _z in instants], "o",
                        color=s.color, ms=4, label=f"x(iT) {s.label}".strip())
                ax.plot([ti for _i, ti, _x, _z in instants], [z[j] for _i, _ti, _x, z in instants], "x",
                        color="k", ms=5, mew=1.0, label="z_i (target)" if s is shown[0] else None)
            ax.set_ylabel(name)
    t_end = max((s.run.state_t_ns[-1] / NS_PER_S for s in shown if s.run.state_t_ns.size), default=0.0)
    for ax, (_name, j) in zip(axes, STATES):
        bound = numbers.x_t_bounds[j]
        lo, hi = ax.get_ylim()
        if bound < 3 * max(abs(lo), abs(hi)):  # draw X_T's bound where it is near the data
            for sgn in (1, -1):
                ax.axhline(sgn * bound, color="k", lw=0.9, ls="-.", label="±X_T bound" if sgn > 0 else None)
        for i in range(1, int(t_end / numbers.period_s + 1e-9) + 1):
            ax.axvline(i * numbers.period_s, color="0.75", lw=0.6, ls="--", zorder=0)
        ax.grid(alpha=0.3)
    for ax in axes:  # each row's legend only where it has something of its own (the X_T bounds)
        if ax is axes[0] or any(ln.get_label() == "±X_T bound" for ln in ax.get_lines()):
            ax.legend(loc="best", fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]  (dashed: planning instants iT)")
    fig.suptitle(f"{head}: states over time", fontsize=11)
    fig.tight_layout()
    return fig


def periods_axis(ax: Any, shown: list[Shown]) -> None:
    """``||x(iT) − z_i|| / c`` per period for each run, against 1; periods ending outside X_T are
    marked, and so are periods whose next plan was infeasible."""
    width = 0.8 / len(shown)
    outside_labelled = False
    for n, s in enumerate(shown):
        c = s.numbers.c
        done = [p for p in s.summary["periods"] if p["dist_to_target"] is not None]
        if not done:
            continue
        i = np.array([p["i"] for p in done], dtype=float) + (n - (len(shown) - 1) / 2) * width
        ratio = np.array([p["dist_to_target"] / c for p in done])
        ax.bar(i, ratio, width=width * 0.9, color=s.color, alpha=0.75, label=f"{s.label or '‖x(iT) − z_i‖ / c'} (max {ratio.max():.2f})")
        out = [k for k, p in enumerate(done) if not p["x_in_XT"]]
        if out:
            ax.plot(i[out], ratio[out] + 0.05, "v", color="k", ms=6,
                    label=None if outside_labelled else "x(iT) outside X_T")
            outside_labelled = True
        bad = [k for k, p in enumerate(done) if p["mpc_feasible"] is False]
        if bad:
            ax.plot(i[bad], np.zeros(len(bad)), "X", color="tab:red", ms=8, label=f"MPC infeasible at iT {s.label}".strip())
    ax.axhline(1.0, color="k", lw=1.2, label="1: back within c of z_i")
    ax.set_xlabel("period i (ends at iT)")
    ax.set_ylabel("‖x(iT) − z_i‖ / c")
    ax.set_title("Return condition per period: periodic safety needs every bar ≤ 1", fontsize=10)
    ax.set_ylim(bottom=0)
    last = max((len(s.summary["periods"]) for s in shown), default=1)
    ax.set_xlim(0.4, last + 0.6)
    ax.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper right", fontsize=7)
