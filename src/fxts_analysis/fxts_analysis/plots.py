"""The paper's figures from a recorded run (matplotlib, Agg), and the comparison of runs.

Fig. 2: ``h_i`` over time with the 0 line and the period boundaries, a band of each period's
guarantee class, and the total input ``u`` with ``±u_max`` and the planner's ``u_m``. Fig. 3: the
p-θ-t trajectory with the circles of ``D_i`` (radius d) and ``C_i`` (radius c) around each target
``z_i``, the p-θ plane with the box ``X_T``, and a zoom on the worst period (the largest
``||x(iT) − z_i|| / c``) and, when it is another, on the one that decides the verdict (the first
that fails), each labelled: ``x(iT)``, ``z_i``, ``C_i``, the edge of ``X_T`` and the period's own
trajectory at every step. The states over time, the per-period ratio and the guarantee per period
are in :mod:`fxts_analysis.plots_states`. ``compare`` overlays several runs on shared axes.

The series come reduced (:mod:`fxts_analysis.plot_data`): what is drawn is every pixel column's
extremes, not every point.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullLocator  # noqa: E402

from fxts_analysis import plot_data  # noqa: E402
from fxts_analysis.plot_data import CLASS_COLOURS, PlotData, Shown, boundary_state, targets, zoom_periods  # noqa: E402
from fxts_analysis.plots_states import guarantee_figure, periods_axis, states_figure  # noqa: E402
from fxts_analysis.report import first_infeasible_text, summary_verdict_text  # noqa: E402
from fxts_analysis.scenarios import Numbers  # noqa: E402

MAX_CIRCLES = 60
"""At most this many targets get their circles in the p-θ plane (evenly spread; the zoom has its own)."""


def deciding_period(*summaries: dict[str, Any]) -> int | None:
    """The period the verdict turns on, over one or more runs: the first that fails in any of
    them (ends outside ``C_i`` or ``X_T``), else the one with the largest ``||x(iT) − z_i|| / c``
    (None: no completed period)."""
    periods = [p for s in summaries for p in s["periods"] if p["dist_to_target"] is not None]
    failed = [int(p["i"]) for p in periods if not (p["within_c"] and p["x_in_XT"])]
    if failed:
        return min(failed)
    return int(max(periods, key=lambda p: p["dist_to_target"])["i"]) if periods else None


def worst_period(*summaries: dict[str, Any]) -> int | None:
    """The period with the largest ``||x(iT) − z_i|| / c`` over one or more runs."""
    periods = [p for s in summaries for p in s["periods"] if p["dist_to_target"] is not None]
    return int(max(periods, key=lambda p: p["dist_to_target"])["i"]) if periods else None


def _circle(center: tuple[float, float], r: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * np.pi, 120)
    return center[0] + r * np.cos(a), center[1] + r * np.sin(a)


def _boundaries(ax: Any, numbers: Numbers, t_end: float) -> None:
    """A dashed line at each planning instant (one a period; for long runs one every few)."""
    n = int(t_end / numbers.period_s + 1e-9)
    every = max(1, n // 60)
    for k, i in enumerate(range(every, n + 1, every)):
        ax.axvline(i * numbers.period_s, color="0.75", lw=0.6, ls="--", zorder=0,
                   label=("planning instants iT" if every == 1 else f"every {every}th iT") if k == 0 else None)


def _t_end(shown: list[Shown]) -> float:
    return max(s.data.t_end for s in shown)


def h_axis(ax: Any, shown: list[Shown]) -> None:
    """h_i(t) of each run. h <= c²/2 always (its value at x = z_i), so the axis stops there; below
    0 it is logarithmic in −h from c²/2 to the data's minimum, with one labelled tick a decade."""
    numbers = shown[0].numbers
    top = numbers.c**2 / 2
    low = top
    for s in shown:
        if s.data.h.size:
            ax.plot(s.data.status_t, s.data.h, lw=1.0, color=s.color, label=f"h_i {s.label}".strip())
            finite = s.data.h[np.isfinite(s.data.h)]
            if finite.size:
                low = max(low, -float(finite.min()))
    ax.axhline(0.0, color="k", lw=0.8, label="h = 0: the edge of C_i")
    ax.axhspan(0.0, top, color="tab:green", alpha=0.08, lw=0, label="h ≥ 0: x in C_i")
    _boundaries(ax, numbers, _t_end(shown))
    decades = np.arange(np.floor(np.log10(top)) + 1, np.floor(np.log10(low)) + 1)
    ax.set_yscale("symlog", linthresh=top, linscale=0.5)
    ax.set_ylim(-low * 1.5 if low > top else -2 * top, top * 1.05)
    ax.yaxis.set_major_locator(FixedLocator([*(-(10.0**d) for d in decades), 0.0, top]))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(FuncFormatter(
        lambda v, _pos: "0" if v == 0 else ("c²/2" if np.isclose(v, top) else f"−1e{np.log10(-v):.0f}")))
    ax.set_ylabel("h_i(x)")
    ax.set_title("Fig. 2 (top): barrier h_i(x) = c²/2 − (x − z_i)ᵀW(x − z_i)/2; dashed: iT", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)


def class_band(ax: Any, shown: list[Shown]) -> None:
    """Each period's guarantee class as a band over [(i-1)T, iT), one row per run."""
    numbers = shown[0].numbers
    T = numbers.period_s
    for row, s in enumerate(shown):
        for p in s.summary.get("periods", []):
            cls = p.get("guarantee")
            if cls in CLASS_COLOURS:
                ax.axvspan((p["i"] - 1) * T, p["i"] * T, ymin=row / len(shown), ymax=(row + 1) / len(shown),
                           color=CLASS_COLOURS[cls], lw=0)
    ax.set_yticks([(row + 0.5) / len(shown) for row in range(len(shown))])
    ax.set_yticklabels([s.label or "class" for s in shown], fontsize=8)
    ax.set_ylim(0, 1)
    counts = (shown[0].summary.get("guarantee") or {}).get("periods") or {}
    ax.legend(handles=[Patch(color=c, label=f"{name} ({counts.get(name, 0)})") for name, c in CLASS_COLOURS.items()],
              loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7, frameon=False)
    ax.set_title("the fixed-time guarantee per period (premises checked at every sample)", fontsize=9)
    ax.tick_params(axis="x", labelbottom=False)


def u_axis(ax: Any, shown: list[Shown]) -> None:
    """The total input u and the planner's u_m of each run, with ±u_max."""
    numbers = shown[0].numbers
    for s in shown:
        if s.data.u.size:
            ax.plot(s.data.cmd_t, s.data.u, lw=1.0, color=s.color, label=f"u {s.label}".strip())
            ax.plot(s.data.cmd_t, s.data.u_m, lw=1.0, ls=":", color=s.color, label=f"u_m (planner) {s.label}".strip())
    for sgn in (1, -1):
        ax.axhline(sgn * numbers.u_max, color="r", lw=0.9, ls="--", label="±u_max" if sgn > 0 else "−u_max")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("voltage [V]")
    ax.set_title("Fig. 2 (bottom): total input u with its bounds, and u_m", fontsize=10)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    keep = [k for k, lab in enumerate(labels) if lab != "−u_max"]
    ax.legend([handles[k] for k in keep], [labels[k] for k in keep], loc="lower right", fontsize=8, ncol=2)


def _spread(items: list[Any], n: int) -> list[Any]:
    if len(items) <= n:
        return items
    idx = np.unique(np.linspace(0, len(items) - 1, n).round().astype(int))
    return [items[k] for k in idx]


def plane_axis(ax: Any, shown: list[Shown]) -> None:
    """The p-θ plane: trajectories, X_T box, targets z_i with the circles of D_i and C_i."""
    numbers = shown[0].numbers
    bp, bth = numbers.x_t_bounds[0], numbers.x_t_bounds[2]
    for s in shown:
        if s.data.x.size:
            ax.plot(s.data.x[:, 0], s.data.x[:, 2], lw=1.2, color=s.color, label=f"x(t) {s.label}".strip())
        for n, (_i, _t, z) in enumerate(_spread(targets(s.data, s.numbers), MAX_CIRCLES)):
            ax.plot(*_circle((z[0], z[2]), s.numbers.d), color="tab:orange", lw=0.5, alpha=0.4,
                    label=("D_i (radius d)" if n == 0 and s is shown[0] else "_D_i"))
            ax.plot(*_circle((z[0], z[2]), s.numbers.c), color=s.color, lw=0.8, alpha=0.8,
                    label=f"C_i (radius c) {s.label}".strip() if n == 0 else "_C_i")
    data0 = shown[0].data
    if data0.x.size:
        ax.plot(data0.x[0, 0], data0.x[0, 2], "go", ms=5, label="x(0)")
        ps = np.concatenate([s.data.x[:, 0] for s in shown if s.data.x.size])
        pad = max(0.3, np.ptp(ps) * 0.2)
        ax.set_xlim(min(ps.min(), -0.1) - pad, max(ps.max(), 0.1) + pad)
        ax.set_ylim(-1.4 * bth, 1.4 * bth)
    ax.add_patch(plt.Rectangle((-bp, -bth), 2 * bp, 2 * bth, fill=False, ec="k", lw=1.2, label="X_T"))
    ax.set_xlabel("p [m]")
    ax.set_ylabel("θ [rad]")
    ax.set_title("Fig. 3: p-θ plane with X_T", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)


def _why(summary_sets: list[dict[str, Any]], i: int, role: str) -> str:
    if role == "worst":
        return "the worst period: largest ‖x(iT) − z_i‖/c"
    failed = [p for s in summary_sets for p in s["periods"] if p["i"] == i
              and p["dist_to_target"] is not None and not (p["within_c"] and p["x_in_XT"])]
    return "decides the verdict: the first period to end outside C_i or X_T" if failed else \
        "decides the verdict: no period fails, this is the nearest to failing"


def zoom_axis(ax: Any, shown: list[Shown], i: int | None, role: str = "worst") -> None:
    """The p-θ plane around x(iT) and z_i of period ``i``: C_i, the edge of X_T, the period's own
    trajectory (every step of ``[(i-1)T, iT + T/10]``) and the numbers. ``role`` says why this
    period is shown (``worst``, ``deciding`` or ``both``)."""
    numbers = shown[0].numbers
    if i is None:
        ax.text(0.5, 0.5, "no completed period", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return
    c = numbers.c
    bp, bth = numbers.x_t_bounds[0], numbers.x_t_bounds[2]
    points, notes = [], []
    for s in shown:
        x, ref = boundary_state(s.data, i), s.data.references.get(i - 1)
        if x is None or ref is None:
            continue
        z = np.asarray(ref["z_target"], dtype=float)
        points += [(x[0], x[2]), (z[0], z[2])]
        ax.plot(*_circle((z[0], z[2]), c), color=s.color, lw=1.0, label=f"C_{i} around z_{i} {s.label}".strip())
        ax.plot(z[0], z[2], "+", color=s.color, ms=9, mew=1.5, label=f"z_{i} (target) {s.label}".strip())
        ax.plot(x[0], x[2], "o", color=s.color, ms=6, label=f"x({i}T) {s.label}".strip())
        window = s.data.windows.get(i)
        if window is not None and len(window[0]):
            ax.plot(window[1][:, 0], window[1][:, 2], lw=1.0, color=s.color, alpha=0.6,
                    label=f"x(t), t in [{i - 1}T, {i}.1T] {s.label}".strip())
        period = next(p for p in s.summary["periods"] if p["i"] == i)
        inside = "in X_T" if period["x_in_XT"] else "NOT in X_T"
        cls = period.get("guarantee")
        why = (f" ({period['failed_premise'].replace('_', ' ')} at step {period['failed_step']:,})"
               if cls and period.get("failed_premise") else "")
        notes.append(f"{s.label + ': ' if s.label else ''}θ({i}T) = {x[2]:.4f}, p({i}T) = {x[0]:.4f}\n"
                     f"‖x − z_{i}‖/c = {period['dist_to_target'] / c:.3f}, {inside}"
                     + (f"\n{cls}{why}" if cls else ""))
    if not points:
        return
    pts = np.array(points)
    centre = pts.mean(axis=0)
    half = float(np.max(np.abs(pts - centre))) + 1.5 * c
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")
    lo, hi = centre[1] - half, centre[1] + half
    shaded = False
    for edge in (bth, -bth):  # the θ edges of X_T in view, the outside shaded
        if lo < edge < hi:
            ax.axhline(edge, color="k", lw=1.4, label="θ edge of X_T")
            ax.axhspan(edge, hi if edge > 0 else lo, color="0.85", zorder=0, lw=0,
                       label=None if shaded else "outside X_T (|θ| > θ_max)")
            shaded = True
    for edge in (bp, -bp):
        if centre[0] - half < edge < centre[0] + half:
            ax.axvline(edge, color="k", lw=1.4, label="p edge of X_T")
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.yaxis.set_major_locator(MaxNLocator(5))
    # The numbers and the legend beside the square frame, not over what it frames.
    ax.text(1.03, 0.0, "\n".join(notes), transform=ax.transAxes, fontsize=7, va="bottom", ha="left",
            bbox={"fc": "white", "ec": "0.7", "alpha": 0.9})
    _edge_inset(ax, shown, i)
    ax.set_xlabel("p [m]")
    ax.set_ylabel("θ [rad]")
    why = ("the worst period, and it decides the verdict" if role == "both"
           else _why([s.summary for s in shown], i, role))
    ax.set_title(f"Zoom on period {i} ({why})\n"
                 "(p-θ projection; the ratio uses all four states)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, framealpha=0.9)


def _edge_inset(ax: Any, shown: list[Shown], i: int) -> None:
    """When x(iT) is closer to the θ edge of X_T than the zoom can show (within c/4), an inset
    magnified around it: whether θ(iT) is under θ_max is then visible, not a few pixels."""
    numbers = shown[0].numbers
    bth = numbers.x_t_bounds[2]
    xs = [(s, x) for s in shown if (x := boundary_state(s.data, i)) is not None]
    margins = [abs(abs(x[2]) - bth) for _s, x in xs]
    if not xs or max(margins) > numbers.c / 4:
        return
    pts = np.array([(x[0], x[2]) for _s, x in xs])
    centre = pts.mean(axis=0)
    half = max(3 * float(np.max(np.abs(pts - centre))), 3 * max(margins), 1e-3)
    edge = bth if centre[1] > 0 else -bth
    inset = ax.inset_axes((0.6, 0.62, 0.37, 0.34))
    inset.axhspan(edge, edge + np.sign(edge) * 10 * half, color="0.85", lw=0, label="outside X_T")
    inset.axhline(edge, color="k", lw=1.2, label="θ_max")
    t_i = i * numbers.period_s
    for s, x in xs:
        window = s.data.windows.get(i)
        if window is not None:
            near = np.abs(window[0] - t_i) <= 10 * numbers.period_s / 100
            inset.plot(window[1][near, 0], window[1][near, 2], color=s.color, lw=1.0, label=f"x(t) near {i}T")
        inset.plot(x[0], x[2], "o", color=s.color, ms=5, label=f"x({i}T)")
        inset.annotate(f"θ = {x[2]:.4f}", (x[0], x[2]), textcoords="offset points", xytext=(6, -10 if x[2] < edge else 4),
                       fontsize=7, color=s.color)
    inset.set_xlim(centre[0] - half, centre[0] + half)
    inset.set_ylim(centre[1] - half, centre[1] + half)
    inset.set_title(f"x({i}T) against θ_max = {bth:g}", fontsize=7)
    inset.tick_params(labelsize=6)
    inset.xaxis.set_major_locator(MaxNLocator(3))
    inset.ticklabel_format(useOffset=False)
    inset.grid(alpha=0.3)


def fig3_3d(data: PlotData, numbers: Numbers, ax: Any) -> None:
    """p-θ-t trajectory with D_i and C_i around each z_i at t = iT."""
    if data.x.size:
        ax.plot(data.x[:, 0], data.x[:, 2], data.t, lw=1.2, label="x(t)")
    for k, (_i, t, z) in enumerate(_spread(targets(data, numbers), MAX_CIRCLES)):
        xs, ys = _circle((z[0], z[2]), numbers.d)
        ax.plot(xs, ys, np.full_like(xs, t), color="tab:orange", lw=0.6, alpha=0.6,
                label="D_i" if k == 0 else "_D_i")
        xs, ys = _circle((z[0], z[2]), numbers.c)
        ax.plot(xs, ys, np.full_like(xs, t), color="tab:red", lw=0.9, label="C_i" if k == 0 else "_C_i")
    ax.set_xlabel("p [m]")
    ax.set_ylabel("θ [rad]")
    ax.set_zlabel("t [s]")
    ax.set_title("Fig. 3: p-θ-t trajectory, D_i and C_i around z_i", fontsize=10)
    ax.legend(loc="upper left", fontsize=7)


def _save(fig: Any, path: Path, dpi: int = 110, *, beside: bool = False) -> Path:
    """Write ``fig`` (laid out already). ``beside``: it has legends or notes beside its panels, which
    the canvas is grown to hold (tight_layout places panels, not what hangs outside them)."""
    # Without a layout engine, savefig does not draw the figure twice.
    fig.set_layout_engine(None)
    fig.savefig(path, dpi=dpi, bbox_inches="tight" if beside else None)
    plt.close(fig)
    return path


def zoom_roles(*summaries: dict[str, Any]) -> list[tuple[int, str]]:
    """``[(period, role)]`` of the zoom panels: the worst period, and the deciding one when it is another."""
    worst, deciding = worst_period(*summaries), deciding_period(*summaries)
    if worst is None:
        return []
    if deciding is None or deciding == worst:
        return [(worst, "both")]
    return [(worst, "worst"), (deciding, "deciding")]


def fig2(shown: Shown, head: str) -> Any:
    """h_i, the guarantee band and u over time."""
    fig, (ax_h, ax_band, ax_u) = plt.subplots(3, 1, figsize=(10, 7.6), sharex=True,
                                              gridspec_kw={"height_ratios": [3, 0.35, 3]})
    h_axis(ax_h, [shown])
    class_band(ax_band, [shown])
    u_axis(ax_u, [shown])
    fig.suptitle(head)
    fig.tight_layout()
    return fig


def fig3(shown: Shown, head: str) -> Any:
    """The 3-D view, the p-θ plane and the zoom(s) on the worst and deciding periods."""
    data, numbers, summary = shown.data, shown.numbers, shown.summary
    roles = zoom_roles(summary) or [(None, "worst")]
    if len(roles) == 1:  # one row: the 3-D view, the plane, the zoom
        fig = plt.figure(figsize=(18, 6))
        panels = [fig.add_subplot(1, 3, k) for k in (2, 3)]
        fig3_3d(data, numbers, fig.add_subplot(1, 3, 1, projection="3d"))
    else:  # the 3-D view and the plane above, the two zooms below
        fig = plt.figure(figsize=(14, 12))
        fig3_3d(data, numbers, fig.add_subplot(2, 2, 1, projection="3d"))
        panels = [fig.add_subplot(2, 2, k) for k in (2, 3, 4)]
    plane_axis(panels[0], [shown])
    for ax, (i, role) in zip(panels[1:], roles):
        zoom_axis(ax, [shown], i, role)
    fig.suptitle(f"{head}: {summary_verdict_text(summary)}")
    fig.tight_layout()
    return fig


def periods_figure(shown: Shown, head: str) -> Any:
    """The return condition per period."""
    fig, ax = plt.subplots(figsize=(10, 4))
    periods_axis(ax, [shown])
    fig.suptitle(head)
    fig.tight_layout()
    return fig


def _states(shown: Shown, head: str) -> Any:
    return states_figure([shown], head)


FIGURES: dict[str, Callable[[Shown, str], Any]] = {
    "fig2.png": fig2, "fig3.png": fig3, "states.png": _states, "periods.png": periods_figure,
    "guarantee.png": guarantee_figure,
}
"""What draws each figure of a run (:data:`fxts_analysis.plot_data.FIGURE_FILES`) from the run and
its title's head."""


def draw(name: str, shown: Shown, head: str, path: Path) -> Path:
    """Draw the run's figure ``name`` (a key of :data:`FIGURES`) into ``path``; returns ``path``."""
    return _save(FIGURES[name](shown, head), path, beside=name == "fig3.png")


def numbers_from_summary(summary: dict[str, Any]) -> Numbers:
    p = summary["parameters"]
    return Numbers(name=summary["scenario"], controller_mode=summary["controller_mode"],
                   period_s=p["period_s"], dt_s=p["dt_s"], c=p["c"], d=p["d"],
                   x_t_bounds=tuple(p["x_t_bounds"]), u_max=p["u_max"], um_max=p["um_max"],
                   duration_s=summary["sim_time_s"])


COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown")


def compare(dirs: list[Path], out: Path) -> Path:
    """Several runs (e.g. FxT vs exponential) overlaid on shared axes: the p-θ plane and the zoom
    on the worst period, h_i and the per-period ratio, u."""
    summaries = [json.loads((d / "summary.json").read_text()) for d in dirs]
    worst = worst_period(*summaries)
    shown = []
    for k, (d, summary) in enumerate(zip(dirs, summaries)):
        data = plot_data.read(d / "run.mcap", summary, namespace=summary.get("namespace", "/"),
                              windows=[w for w in (worst,) if w is not None])
        shown.append(Shown(data, numbers_from_summary(summary), summary,
                           label=f"{summary['controller_mode']} ({d.name})", color=COLORS[k % len(COLORS)]))
    fig = plt.figure(figsize=(15, 14))
    grid = fig.add_gridspec(3, 2, height_ratios=[1.3, 1, 1])
    plane_axis(fig.add_subplot(grid[0, 0]), shown)
    zoom_axis(fig.add_subplot(grid[0, 1]), shown, worst, "worst")
    ax_h = fig.add_subplot(grid[1, 0])
    h_axis(ax_h, shown)
    periods_axis(fig.add_subplot(grid[1, 1]), shown)
    u_axis(fig.add_subplot(grid[2, :], sharex=ax_h), shown)
    fig.suptitle("; ".join(f"{s.label}: {summary_verdict_text(s.summary)}, "
                           f"{first_infeasible_text(s.summary['first_mpc_infeasible_period'])}" for s in shown),
                 fontsize=11)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    return _save(fig, out / "compare.png", dpi=100, beside=True)


__all__ = ["CLASS_COLOURS", "FIGURES", "Shown", "compare", "deciding_period", "draw", "worst_period", "zoom_periods",
           "zoom_roles"]
