"""The paper's figures from a recorded run (matplotlib, Agg) and the run's ``report.md``.

Fig. 2: ``h_i`` over time with the 0 line and the period boundaries; the total input ``u`` with
``±u_max`` and the planner's ``u_m``. Fig. 3: the p-θ-t trajectory with the circles of ``D_i``
(radius d) and ``C_i`` (radius c) around each target ``z_i`` projected to p-θ, and the p-θ plane
with the box ``X_T``. ``compare`` puts two runs (FxT and exponential) side by side.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fxts_bringup.scenarios import Numbers  # noqa: E402
from fxts_bringup.summary import NS_PER_S, Run, load_run  # noqa: E402

MAX_POINTS = 6000


def _stride(n: int) -> int:
    return max(1, n // MAX_POINTS)


def _targets(run: Run, numbers: Numbers) -> list[tuple[int, float, np.ndarray]]:
    """``(i, iT, z_i)`` for every period whose target is known (z_i from the plan made at (i-1)T)."""
    last_t = run.state_t_ns[-1] / NS_PER_S if run.state_t_ns.size else 0.0
    out = []
    for period, ref in sorted(run.references.items()):
        i = period + 1
        t = i * numbers.period_s
        if t <= last_t + 1e-12:
            out.append((i, t, np.array(ref["z_target"])))
    return out


def _circle(center: tuple[float, float], r: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * np.pi, 120)
    return center[0] + r * np.cos(a), center[1] + r * np.sin(a)


def fig2(run: Run, numbers: Numbers, ax_h: Any, ax_u: Any, label: str = "") -> None:
    """h_i(t) and u(t) on two axes."""
    T = numbers.period_s
    if run.h.size:
        s = _stride(run.h.size)
        t = run.status_t_ns[::s] / NS_PER_S
        ax_h.plot(t, run.h[::s], lw=1.0, label=f"h_i {label}".strip())
    ax_h.axhline(0.0, color="k", lw=0.8)
    t_end = run.state_t_ns[-1] / NS_PER_S if run.state_t_ns.size else numbers.duration_s
    for i in range(1, int(t_end / T + 1e-9) + 1):
        ax_h.axvline(i * T, color="0.6", lw=0.6, ls="--")
    ax_h.set_ylabel("h_i(x) = c²/2 − (x − z_i)ᵀW(x − z_i)/2")
    ax_h.set_title("Fig. 2 (top): barrier h_i; dashed: period boundaries iT")
    ax_h.set_yscale("symlog", linthresh=max(numbers.c**2 / 2, 1e-9))
    ax_h.grid(alpha=0.3)
    if run.u.size and run.state_t_ns.size:
        dt = numbers.dt_s
        s = _stride(run.u.size)
        t = run.cmd_step[::s] * dt
        ax_u.plot(t, run.u[::s], lw=1.0, label=f"u total {label}".strip())
        ax_u.plot(t, run.u_m[::s], lw=1.0, ls="-.", label=f"u_m (planner) {label}".strip())
    for sgn in (1, -1):
        ax_u.axhline(sgn * numbers.u_max, color="r", lw=0.9, ls="--",
                     label="±u_max" if sgn > 0 else None)
    ax_u.set_xlabel("t [s]")
    ax_u.set_ylabel("voltage [V]")
    ax_u.set_title("Fig. 2 (bottom): total input u with its bounds, and u_m")
    ax_u.grid(alpha=0.3)
    ax_u.legend(loc="upper right", fontsize=8)


def fig3_plane(run: Run, numbers: Numbers, ax: Any, label: str = "") -> None:
    """The p-θ plane: trajectory, X_T box, targets z_i with the circles of D_i and C_i."""
    bp, bth = numbers.x_t_bounds[0], numbers.x_t_bounds[2]
    if run.x.size:
        s = _stride(len(run.x))
        ax.plot(run.x[::s, 0], run.x[::s, 2], lw=1.2, label=f"x(t) {label}".strip())
        ax.plot(run.x[0, 0], run.x[0, 2], "go", ms=5, label="x(0)")
    ax.add_patch(plt.Rectangle((-bp, -bth), 2 * bp, 2 * bth, fill=False, ec="k", lw=1.2, label="X_T"))
    for k, (_i, _t, z) in enumerate(_targets(run, numbers)):
        ax.plot(*_circle((z[0], z[2]), numbers.d), color="tab:orange", lw=0.6, alpha=0.6,
                label="D_i (radius d)" if k == 0 else None)
        ax.plot(*_circle((z[0], z[2]), numbers.c), color="tab:red", lw=0.8,
                label="C_i (radius c)" if k == 0 else None)
        ax.plot(z[0], z[2], "r.", ms=3)
    if run.x.size:
        pad_p = max(0.3, np.ptp(run.x[:, 0]) * 0.2)
        ax.set_xlim(min(run.x[:, 0].min(), -0.1) - pad_p, max(run.x[:, 0].max(), 0.1) + pad_p)
        ax.set_ylim(-1.4 * bth, 1.4 * bth)
    ax.set_xlabel("p [m]")
    ax.set_ylabel("θ [rad]")
    ax.set_title(f"Fig. 3: p-θ plane with X_T {label}".strip())
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)


def fig3_3d(run: Run, numbers: Numbers, ax: Any) -> None:
    """p-θ-t trajectory with D_i and C_i around each z_i at t = iT."""
    if run.x.size:
        s = _stride(len(run.x))
        ax.plot(run.x[::s, 0], run.x[::s, 2], run.state_t_ns[::s] / NS_PER_S, lw=1.2, label="x(t)")
    for k, (_i, t, z) in enumerate(_targets(run, numbers)):
        xs, ys = _circle((z[0], z[2]), numbers.d)
        ax.plot(xs, ys, np.full_like(xs, t), color="tab:orange", lw=0.6, alpha=0.6,
                label="D_i" if k == 0 else None)
        xs, ys = _circle((z[0], z[2]), numbers.c)
        ax.plot(xs, ys, np.full_like(xs, t), color="tab:red", lw=0.9, label="C_i" if k == 0 else None)
    ax.set_xlabel("p [m]")
    ax.set_ylabel("θ [rad]")
    ax.set_zlabel("t [s]")
    ax.set_title("Fig. 3: p-θ-t trajectory, D_i and C_i around z_i")
    ax.legend(loc="upper left", fontsize=7)


def run_plots(run: Run, numbers: Numbers, out: Path) -> list[Path]:
    """Write fig2.png and fig3.png into ``out``; return their paths."""
    files = []
    fig, (ax_h, ax_u) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    fig2(run, numbers, ax_h, ax_u)
    fig.suptitle(f"{numbers.name}: controller {numbers.controller_mode}, T = {numbers.period_s} s, "
                 f"c = {numbers.c}, d = {numbers.d}")
    fig.tight_layout()
    files.append(out / "fig2.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(13, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    fig3_3d(run, numbers, ax3)
    fig3_plane(run, numbers, fig.add_subplot(1, 2, 2))
    fig.suptitle(f"{numbers.name}: controller {numbers.controller_mode}")
    fig.tight_layout()
    files.append(out / "fig3.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def numbers_from_summary(summary: dict[str, Any]) -> Numbers:
    p = summary["parameters"]
    return Numbers(name=summary["scenario"], controller_mode=summary["controller_mode"],
                   period_s=p["period_s"], dt_s=p["dt_s"], c=p["c"], d=p["d"],
                   x_t_bounds=tuple(p["x_t_bounds"]), u_max=p["u_max"], um_max=p["um_max"],
                   duration_s=summary["sim_time_s"])


def compare(dirs: list[Path], out: Path) -> Path:
    """Side-by-side p-θ planes, h_i and u of several runs (e.g. FxT vs exponential)."""
    runs = []
    for d in dirs:
        summary = json.loads((d / "summary.json").read_text())
        runs.append((d, summary, numbers_from_summary(summary), load_run(d / "run.mcap", summary.get("namespace", "/"))))
    n = len(runs)
    fig, axes = plt.subplots(3, n, figsize=(6.5 * n, 12), squeeze=False)
    for col, (d, summary, numbers, run) in enumerate(runs):
        label = f"{numbers.controller_mode}"
        fig3_plane(run, numbers, axes[0][col], label=f"({label}, {d.name})")
        fig2(run, numbers, axes[1][col], axes[2][col], label=label)
        verdict = "periodically safe" if summary["periodic_safety"] else "NOT periodically safe"
        axes[0][col].set_title(f"{d.name}: {label}: {verdict}, first infeasible MPC period "
                               f"{summary['first_mpc_infeasible_period']}", fontsize=9)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "compare.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_report(out: Path, summary: dict[str, Any], files: list[Path]) -> Path:
    """``report.md`` with the verdict at the top, the key numbers, the periods and the figures."""
    safe = summary["periodic_safety"]
    ratio = summary["max_dist_ratio"]
    lines = [
        f"# Run report: {summary['scenario']} ({summary['controller_mode']})",
        "",
        f"**Verdict: {'periodically safe' if safe else 'NOT periodically safe'}** — "
        f"max ‖x(iT) − z_i‖ / c = {'n/a' if ratio is None else f'{ratio:.3g}'}, "
        f"max |u| = {summary['max_abs_u'] if summary['max_abs_u'] is None else round(summary['max_abs_u'], 4)} V "
        f"(bound {summary['parameters']['u_max']} V), left the safe set X: {summary['left_safe_set']}, "
        f"first infeasible MPC period: {summary['first_mpc_infeasible_period']}.",
        "",
        f"- simulated {summary['sim_time_s']:.4f} s in {summary['wall_time_s']:.1f} s of wall time "
        f"({summary['steps']} steps); periods completed: {summary['periods_completed']}",
        f"- periods where x(t) left X_T: {summary['left_target_set_periods'] or 'none'}",
        f"- controller statuses: {summary['controller_status_counts']}",
        f"- planner statuses: {summary['planner_status_counts']}",
        f"- messages recorded: {sum(summary['messages_recorded'].values())}; published but not "
        f"recorded: {summary['messages_missing'] or 'none'}",
        "",
        "| i | t [s] | ‖x(iT) − z_i‖ | / c | x(iT) ∈ X_T | MPC feasible at iT |",
        "|---|---|---|---|---|---|",
    ]
    c = summary["parameters"]["c"]
    for p in summary["periods"]:
        dist = p["dist_to_target"]
        lines.append(f"| {p['i']} | {p['t']:.3g} | {'n/a' if dist is None else f'{dist:.3g}'} | "
                     f"{'n/a' if dist is None else f'{dist / c:.3g}'} | {p['x_in_XT']} | {p['mpc_feasible']} |")
    lines.append("")
    for f in files:
        lines += [f"![{f.stem}]({f.name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
