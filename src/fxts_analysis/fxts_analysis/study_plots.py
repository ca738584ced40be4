"""The figures of a study (fxts_analysis.study): each parameter set's worst period, and every period."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_periods", "plot_worst"]

Results = dict[tuple[str, str], dict[str, Any]]


def _pyplot() -> Any:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _title(fig: Any, text: str, fontsize: float = 9) -> None:
    """The figure's title, wrapped to its width (a study of one case makes a narrow figure); the
    figure's constrained layout makes room for it above the panels."""
    chars = max(40, int(fig.get_figwidth() * 72 / (0.55 * fontsize)))
    fig.suptitle(textwrap.fill(text, chars), fontsize=fontsize)


def plot_worst(name: str, labels: Sequence[str], cases: Sequence[str], results: Results, path: Path) -> None:
    """One panel per case: the max over periods of ||x(iT) - z_i|| / c for each set (log scale),
    green when <= 1 with the MPC feasible throughout, orange when > 1, red when the MPC was
    infeasible at some period (its first one written at the bar)."""
    plt = _pyplot()
    from matplotlib.ticker import NullFormatter  # noqa: PLC0415

    height = 1.2 + 0.28 * len(labels)
    fig, axes = plt.subplots(1, len(cases), figsize=(5.0 * len(cases) + 2.0, height), sharey=True, squeeze=False,
                             layout="constrained")
    y = np.arange(len(labels))
    for ax, case in zip(axes[0], cases, strict=True):
        rows = [results[(label, case)] for label in labels]
        worst = np.array([r["max_dist_ratio"] for r in rows])
        colours = ["tab:red" if r["first_mpc_infeasible_period"] is not None
                   else ("tab:green" if r["max_dist_ratio"] <= 1.0 else "tab:orange") for r in rows]
        ax.barh(y, worst, color=colours, height=0.7)
        ax.axvline(1.0, color="black", ls="--", lw=1.0)
        ax.axvline(worst[0], color="grey", ls=":", lw=1.0)
        for yi, (w, r) in enumerate(zip(worst, rows, strict=True)):
            note = f"{w:.2f}" + (f"  MPC inf. at {r['first_mpc_infeasible_period']}"
                                 if r["first_mpc_infeasible_period"] is not None else "")
            ax.text(w * 1.04, yi, note, va="center", fontsize=7)
        ax.set_xscale("log")
        ax.set_xlim(min(0.5, worst.min() * 0.8), worst.max() * 3.0)
        ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 3, 5, 10, 20, 50, 100) if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("max_i ||x(iT) - z_i|| / c  (dashed: c; dotted: the first set)")
        ax.set_title(case)
        ax.grid(axis="x", alpha=0.3, which="both")
    axes[0][0].set_yticks(y, labels, fontsize=8)
    axes[0][0].invert_yaxis()
    _title(fig, f"{name}: worst period per parameter set (green: <= c and MPC feasible throughout; orange: > c; "
           "red: MPC infeasible)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_periods(name: str, labels: Sequence[str], cases: Sequence[str], results: Results, path: Path) -> None:
    """One panel per case: ||x(iT) - z_i|| / c for every set (rows) and period (columns), blue below
    c and red above it; x where the plan made at iT was infeasible."""
    plt = _pyplot()
    from matplotlib.colors import TwoSlopeNorm  # noqa: PLC0415
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    height = 1.4 + 0.28 * len(labels)
    fig, axes = plt.subplots(1, len(cases), figsize=(5.0 * len(cases) + 2.5, height), squeeze=False,
                             layout="constrained")
    # Above 3 c the colour saturates: what matters is below or above c, and by how much near it.
    top = min(3.0, max(2.0, max(max(r["ratios"], default=1.0) for r in results.values())))
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=top)
    image = None
    for j, (ax, case) in enumerate(zip(axes[0], cases, strict=True)):
        rows = [results[(label, case)] for label in labels]
        periods = max(len(r["ratios"]) for r in rows)
        grid = np.full((len(labels), periods), np.nan)
        for i, r in enumerate(rows):
            grid[i, : len(r["ratios"])] = r["ratios"]
        image = ax.imshow(grid, aspect="auto", cmap="RdBu_r", norm=norm, interpolation="nearest",
                          extent=(0.5, periods + 0.5, len(labels) - 0.5, -0.5))
        for i, r in enumerate(rows):
            bad = [p for p in r["infeasible_periods"] if 1 <= p <= periods]
            ax.plot(bad, [i] * len(bad), "kx", ms=5)
        ax.set_yticks(range(len(labels)), labels if j == 0 else [""] * len(labels), fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("period i (x: the plan made at iT infeasible)")
        ax.set_title(case)
    fig.colorbar(image, ax=axes[0].tolist(), label="||x(iT) - z_i|| / c", shrink=0.9, extend="max")
    _title(fig, f"{name}: every period's distance to its target")
    fig.savefig(path, dpi=110)
    plt.close(fig)
