"""The states over time, the per-period return condition and the guarantee per period.

``states_figure``: p, ṗ, θ, θ̇ against t with the bounds of ``X_T``, the planning instants ``iT``
(dashed), ``x(iT)`` (dots) and the targets ``z_i`` (crosses). ``periods_axis``: the ratio
``||x(iT) − z_i|| / c`` of each completed period against the line 1 (periodic safety asks every
period to end at or below it), as the verdict computed it: the values are the summary's own
``periods[].dist_to_target`` (:func:`fxts_analysis.summary.summarize`), not recomputed here.
``guarantee_figure``: the same ratio coloured by each period's guarantee class, over a grid of
the theorem's premises that shows which failed in which period, and which failed first.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from fxts_analysis.guarantee import PREMISES, SAMPLED_DATA
from fxts_analysis.plot_data import CLASS_COLOURS, Shown, boundary_state, targets

STATES = (("p [m]", 0), ("ṗ [m/s]", 1), ("θ [rad]", 2), ("θ̇ [rad/s]", 3))


def states_figure(shown: list[Shown], head: str) -> Any:
    """A figure of the four states over time (one row each, shared t axis)."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    numbers = shown[0].numbers
    for s in shown:
        data = s.data
        if not data.x.size:
            continue
        planned = targets(data, s.numbers)
        instants = [(i, ti, boundary_state(data, i), z) for i, ti, z in planned]
        instants = [(i, ti, x, z) for i, ti, x, z in instants if x is not None]
        many = len(instants) > 60  # markers every period would hide the trajectory
        for ax, (name, j) in zip(axes, STATES):
            ax.plot(data.t, data.x[:, j], lw=1.1, color=s.color, label=f"x(t) {s.label}".strip())
            if instants:
                ax.plot([ti for _i, ti, _x, _z in instants], [x[j] for _i, _ti, x, _z in instants], "o",
                        color=s.color, ms=2 if many else 4, label=f"x(iT) {s.label}".strip())
                ax.plot([ti for _i, ti, _x, _z in instants], [z[j] for _i, _ti, _x, z in instants], "x",
                        color="k", ms=3 if many else 5, mew=1.0, label="z_i (target)" if s is shown[0] else "_z_i")
            ax.set_ylabel(name)
    t_end = max((s.data.t_end for s in shown), default=0.0)
    n = int(t_end / numbers.period_s + 1e-9)
    every = max(1, n // 60)
    for ax, (_name, j) in zip(axes, STATES):
        bound = numbers.x_t_bounds[j]
        lo, hi = ax.get_ylim()
        if bound < 3 * max(abs(lo), abs(hi)):  # draw X_T's bound where it is near the data
            for sgn in (1, -1):
                ax.axhline(sgn * bound, color="k", lw=0.9, ls="-.", label="±X_T bound" if sgn > 0 else "_X_T bound")
        for i in range(every, n + 1, every):
            ax.axvline(i * numbers.period_s, color="0.75", lw=0.6, ls="--", zorder=0, label="_iT")
        ax.grid(alpha=0.3)
    for ax in axes:  # each row's legend only where it has something of its own (the X_T bounds)
        if ax is axes[0] or any(ln.get_label() == "±X_T bound" for ln in ax.get_lines()):
            ax.legend(loc="best", fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]  (dashed: planning instants iT" + (f", every {every}th)" if every > 1 else ")"))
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
    tallest = max((p["dist_to_target"] / s.numbers.c for s in shown for p in s.summary["periods"]
                   if p["dist_to_target"] is not None), default=1.0)
    ax.set_ylim(0, 1.4 * max(tallest, 1.0))  # room above the bars for the legend
    last = max((len(s.summary["periods"]) for s in shown), default=1)
    ax.set_xlim(0.4, last + 0.6)
    ax.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper right", fontsize=7)
    if not any(p["dist_to_target"] is not None for s in shown for p in s.summary["periods"]):
        _no_period(ax)


def guarantee_figure(shown: Shown, head: str) -> Any:
    """The ratio per period coloured by its guarantee class, above a grid of the premises: a cell
    is filled where that premise failed in that period (dark: the one that failed first)."""
    periods = [p for p in shown.summary.get("periods", []) if p.get("guarantee")]
    fig, (ax_r, ax_p) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, gridspec_kw={"height_ratios": [2, 1.6]})
    c = shown.numbers.c
    rows = [*PREMISES, SAMPLED_DATA]
    if periods:
        i = np.array([p["i"] for p in periods])
        ratio = np.array([p["dist_to_target"] / c if p["dist_to_target"] is not None else 0.0 for p in periods])
        colours = [CLASS_COLOURS[p["guarantee"]] for p in periods]
        ax_r.bar(i, ratio, width=0.85, color=colours)
        grid = np.zeros((len(rows), len(periods)))
        for k, p in enumerate(periods):
            for name in p.get("failed_premises") or {}:
                grid[rows.index(name), k] = 1.0
            if p.get("failed_premise") in rows:
                grid[rows.index(p["failed_premise"]), k] = 2.0
        ax_p.imshow(grid, aspect="auto", cmap=plt.matplotlib.colors.ListedColormap(["white", "0.75", "0.2"]),
                    vmin=0, vmax=2, extent=(i[0] - 0.5, i[-1] + 0.5, len(rows) - 0.5, -0.5), interpolation="nearest")
    ax_r.axhline(1.0, color="k", lw=1.2, label="1: back within c of z_i")
    counts = (shown.summary.get("guarantee") or {}).get("periods") or {}
    handles = [plt.matplotlib.patches.Patch(color=col, label=f"{name}: {counts.get(name, 0)} periods")
               for name, col in CLASS_COLOURS.items()]
    ax_r.legend(handles=[*handles, *ax_r.get_legend_handles_labels()[0]], loc="upper right", fontsize=7)
    ax_r.set_ylabel("‖x(iT) − z_i‖ / c")
    ax_r.set_ylim(bottom=0)
    ax_r.set_title("The fixed-time guarantee per period: guaranteed = every premise held at every sample and\n"
                   "the period ended within c; observed = ended within c although a premise failed", fontsize=9)
    ax_r.grid(alpha=0.3, axis="y")
    ax_p.set_yticks(range(len(rows)))
    ax_p.set_yticklabels([r.replace("_", " ") for r in rows], fontsize=7)
    ax_p.set_xlabel("period i (ends at iT)")
    ax_p.set_title("premises that failed (dark: the first, by step; 'sampled data': all held, the end did not)",
                   fontsize=9)
    ax_p.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
    if not periods:
        _no_period(ax_r)
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    return fig


def _no_period(ax: Any) -> None:
    """Say so on an axis of per-period values when the run has no completed period."""
    ax.text(0.5, 0.5, "no completed period: the run ended before its first planning instant T",
            transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.3")
    ax.xaxis.set_major_locator(plt.NullLocator())
