"""Where the fixed-time guarantee can hold on the Segway, computed from the paper's inequalities.

Three results (docs/reproduction.md §7 states them with their proofs; ``python -m
fxts_analysis.guarantee_region`` regenerates the table and the figure):

1. **Not a priori, for any parameters.** With the target at rest (``z_v = z_ω = 0``, as every
   run's final target ``0``) and the error in the p-θ plane (``e_v = e_ω = 0``), ``f`` and ``g``
   have no p or θ component there, so ``L_f h = L_g h = 0`` for any ``W``: no input changes ``h``.
   The condition then needs ``δ >= α(V^(γ1-1) + V^(γ2-1))``, i.e. ``ρ = (y + 1/y)/2`` with
   ``y = V^(1/μ)`` (:func:`null_plane_rho`), which exceeds Assumption 3's ``r̄`` near ``C_i``
   (``y -> 0``) and is ``>= 1`` everywhere, and ``V`` stays put. Such points lie in ``D_i \\ C_i`` for
   every ``(T, c, d, α, u_max)``: Assumption 3 and the fixed-time bound cannot be shown for all of
   ``D_i``; a period can only be checked along its own trajectory (the classes of
   :mod:`fxts_analysis.guarantee`).

2. **Along a period, necessary conditions** (:func:`check_period`): from the period's start
   ``e_0 = x((i-1)T) - z_i`` the premises imply, by comparison, ``V(t) <= Φ_ρ(t)`` where
   ``Φ_ρ`` solves ``Φ' = 2αρΦ - αΦ^γ1 - αΦ^γ2`` from ``V_0`` with ``ρ = ρ_max <= r̄`` and reaches 0
   by ``T`` (the settling premise). The largest admissible ``ρ`` is the largest ``ρ <= r̄`` with
   ``τ(V_0, ρ) <= T`` (:func:`fxts_analysis.guarantee.settling_time_bound` grows with ``ρ``), and
   none exists when ``τ(V_0, 0) = (μ/α) atan(V_0^(1/μ)) > T``: that bounds ``α`` from below. Then
   some input ``|u| <= u_max`` must keep the error inside the shrinking ellipsoids
   ``e'We <= c² + 2Φ_ρ(t)`` (and inside ``C_i`` once ``Φ_ρ = 0``). For the planner's own linear model
   ``ė = A e + B u + A z_i`` with the input held on ``M`` pieces this is a second-order cone
   feasibility problem; it is checked at the pieces' ends only, a relaxation, so *infeasible*
   proves that no input can meet the premises from ``e_0`` (for the linear model), while feasible
   proves nothing. The same problem without the ellipsoids gives the best end error any input
   can reach, ``min ||e(T)||_W / c`` (docs/reproduction.md §4's number, for the weighted norm).

3. **Which parameters, and the paper's scenarios** (:func:`scan`): the period starts of a
   scenario's closed-loop run, for each configuration, on a grid of ``α``; the region is the set
   of ``(T, c, d, α, u_max, W)`` for which the conditions hold, period by period.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from fxts_analysis.guarantee import settling_integral, settling_time_bound

__all__ = ["PeriodCheck", "check_period", "null_plane_rho", "scan"]

PIECES = 40
"""Input pieces per period in the cone problem (5 ms each at T = 0.2 s)."""
ALPHAS = tuple(float(a) for a in np.geomspace(0.1, 300.0, 19))
"""The grid of α (1/s) the scan checks."""


def null_plane_rho(v: float | np.ndarray, mu: float) -> float | np.ndarray:
    """``ρ = δ/(2α)`` the condition needs where ``L_f h = L_g h = 0``: ``(y + 1/y)/2``, ``y = V^(1/μ)``."""
    y = np.asarray(v, dtype=float) ** (1.0 / mu)
    return 0.5 * (y + 1.0 / y)


def _discrete(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e^{Ah}, ∫_0^h e^{As} ds B, ∫_0^h e^{As} ds)``."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = a
    m[:n, n:] = np.eye(n)
    e = scipy.linalg.expm(m * h)
    return e[:n, :n], e[:n, n:] @ b, e[:n, n:]


def envelope(v0: float, rho: float, alpha: float, mu: float, t: np.ndarray) -> np.ndarray:
    """``Φ_ρ(t)``: the comparison system's ``V`` from ``v0`` (0 once it has settled). Needs
    ``τ(v0, ρ)`` finite (``q > 0`` on ``[0, y_0]``, so ``y`` falls monotonically)."""
    if v0 <= 0.0:
        return np.zeros_like(t)
    y0 = v0 ** (1.0 / mu)
    ys = np.linspace(0.0, y0, 4001)
    left = np.array([settling_integral(float(y), rho) for y in ys])  # time to 0 from y, in units of mu/alpha
    t_of_y = (left[-1] - left) * mu / alpha  # the time at which y is reached from y0
    y = np.interp(t, t_of_y[::-1], ys[::-1], right=0.0)
    return y**mu


@dataclass
class PeriodCheck:
    """The cone problem of one ``(T, W, c, u_max)`` for the linear model, built once (cvxpy, DPP)."""

    period_s: float
    weights: tuple[float, ...]
    c: float
    u_max: float
    pieces: int = PIECES
    _problem: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        import cvxpy as cp  # noqa: PLC0415
        from segway_sim.model import linearization  # noqa: PLC0415

        a, b = linearization()
        ad, bd, s = _discrete(a, b, self.period_s / self.pieces)
        m = self.pieces
        self.e0 = cp.Parameter(4)
        self.drift = cp.Parameter(4)  # A z_i
        self.bound = cp.Parameter(m, nonneg=True)  # sqrt(c^2 + 2 Phi(t_k)) / c, k = 1..M
        self.use = cp.Parameter(m, nonneg=True)  # 1: the ellipsoid at t_k is imposed, 0: not
        self.u = cp.Variable(m)
        self.slack = cp.Variable()
        wh = np.diag(np.sqrt(self.weights)) / self.c
        cons = [cp.abs(self.u) <= self.u_max]
        # e_k = Ad^k e0 + sum_{j<k} Ad^(k-1-j) (Bd u_j + S A z_i), as constant matrices times the parameters.
        powers = [np.eye(4)]
        for _ in range(m):
            powers.append(ad @ powers[-1])
        g = np.zeros((4, m))
        h = np.zeros((4, 4))
        e = None
        for k in range(1, m + 1):
            g = ad @ g
            g[:, k - 1] = bd
            h = ad @ h + s
            e = powers[k] @ self.e0 + g @ self.u + h @ self.drift
            cons.append(cp.norm(wh @ e) <= self.bound[k - 1] + self.slack + 1e3 * (1 - self.use[k - 1]))
        cons.append(cp.norm(wh @ e) <= 1.0 + self.slack)
        self._final = e
        self._problem = cp.Problem(cp.Minimize(self.slack), cons)

    def margin(self, e0: np.ndarray, z: np.ndarray, bound: np.ndarray | None) -> float:
        """``min s`` with every imposed ellipsoid grown by ``s c`` (and ``C_i`` at ``T`` too): the
        conditions can hold for the linear model only if ``s <= 0``. ``bound`` (per piece, in units
        of c) None: only the end condition (the best end error is then ``1 + s`` times c)."""
        import cvxpy as cp  # noqa: PLC0415
        from segway_sim.model import linearization  # noqa: PLC0415

        a, _b = linearization()
        self.e0.value = np.asarray(e0, dtype=float)
        self.drift.value = a @ np.asarray(z, dtype=float)
        if bound is None:
            self.bound.value = np.zeros(self.pieces)
            self.use.value = np.zeros(self.pieces)
        else:
            self.bound.value = np.asarray(bound, dtype=float)
            self.use.value = np.ones(self.pieces)
        self._problem.solve(solver=cp.CLARABEL)
        return float(self.slack.value)


def check_period(check: PeriodCheck, e0: np.ndarray, z: np.ndarray, *, alpha: float, mu: float, r_bar: float
                 ) -> dict[str, Any]:
    """The necessary conditions of result 2 for one period start and one ``α``."""
    w = np.asarray(check.weights)
    c, T = check.c, check.period_s
    v0 = 0.5 * (float(e0 @ (w * e0)) - c * c)
    out: dict[str, Any] = {"alpha": alpha, "v0": v0}
    if settling_time_bound(v0, 0.0, alpha, mu) > T:
        out.update(ok=False, why="settling: τ(V_0, 0) > T", rho=None, margin=None)
        return out
    lo, hi = 0.0, r_bar
    if settling_time_bound(v0, hi, alpha, mu) > T:
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if settling_time_bound(v0, mid, alpha, mu) <= T else (lo, mid)
    rho = lo if settling_time_bound(v0, hi, alpha, mu) > T else hi
    t = np.arange(1, check.pieces + 1) * T / check.pieces
    phi = envelope(v0, rho, alpha, mu, t)
    margin = check.margin(e0, z, np.sqrt(c * c + 2.0 * phi) / c)
    out.update(ok=margin <= 1e-6, why=None if margin <= 1e-6 else "no input keeps V under the envelope",
               rho=rho, margin=margin)
    return out


def _alpha_rules(mu: float, k: float, r: float, period_s: float) -> dict[str, float]:
    from fxts_controller.fxt_params import alpha_matlab, alpha_paper  # noqa: PLC0415

    return {"matlab": alpha_matlab(mu, k, period_s), "paper": alpha_paper(mu, k, r, period_s)}


@dataclass(frozen=True)
class Config:
    """One configuration of the scan: a scenario and changes to its controller, planner and plant."""

    label: str
    scenario: str
    controller: dict[str, Any] = field(default_factory=dict)
    planner: dict[str, Any] = field(default_factory=dict)
    u_max: float | None = None


def period_starts(config: Config) -> tuple[Any, list[tuple[int, np.ndarray, np.ndarray]]]:
    """The settings and ``[(i, e_0, z_i)]`` of every period of the configuration's closed-loop run."""
    from fxts_analysis.closed_loop import run_closed_loop  # noqa: PLC0415
    from fxts_analysis.sweep import loop_settings  # noqa: PLC0415

    s = loop_settings(config.scenario, controller=config.controller, planner=config.planner)
    if config.u_max is not None:
        s = replace(s, plant=replace(s.plant, u_max=config.u_max),
                    controller=replace(s.controller, u_max=config.u_max))
    r = run_closed_loop(s)
    n = s.steps_per_period
    out = []
    for plan in r.plans:
        i = plan.i + 1
        if i * n < len(r.x):
            out.append((i, r.x[(i - 1) * n] - plan.z_target, np.asarray(plan.z_target)))
    return s, out


def scan(configs: Sequence[Config], alphas: Sequence[float] = ALPHAS) -> list[dict[str, Any]]:
    """For each configuration and each of its period starts: the best end error any input reaches,
    and on the grid of ``α`` whether the necessary conditions hold."""
    rows = []
    for cfg in configs:
        s, starts = period_starts(cfg)
        ctl = s.controller
        p = ctl.fxt
        check = PeriodCheck(p.period_s, tuple(ctl.barrier_weights), p.c, s.plant.u_max)
        rules = _alpha_rules(p.mu, p.k, p.r, p.period_s)
        periods = []
        for i, e0, z in starts:
            best = 1.0 + check.margin(e0, z, None)
            ok = [check_period(check, e0, z, alpha=a, mu=p.mu, r_bar=ctl.r_bar)["ok"] if best <= 1.0 + 1e-6 else False
                  for a in alphas]
            periods.append({"i": i, "best_end_ratio_W": best, "alpha_ok": ok,
                            "v0": 0.5 * (float(e0 @ (np.asarray(ctl.barrier_weights) * e0)) - p.c**2)})
        rows.append({"label": cfg.label, "scenario": cfg.scenario, "period_s": p.period_s, "c": p.c, "d": p.d,
                     "u_max": s.plant.u_max, "weights": list(ctl.barrier_weights), "mu": p.mu, "k": p.k,
                     "r_bar": ctl.r_bar, "alpha_used": p.alpha, "alpha_rules": rules, "alphas": list(alphas),
                     "periods": periods})
    return rows


_I = (1.0, 1.0, 1.0, 1.0)
DEFAULT_CONFIGS = (
    Config("paper1 (defaults: W = diag(10,1,10,1), cheap slack)", "paper1"),
    Config("paper1, W = I (the paper's h)", "paper1", controller={"barrier_weights": _I}),
    Config("paper1, W = I, slack ≤ 2αr̄ (Assumption 3), w_δ = 1", "paper1",
           controller={"barrier_weights": _I, "slack_bound": "assumption3", "w_delta": 1.0}),
    Config("paper1, W = I, u_max = 100 V", "paper1", controller={"barrier_weights": _I}, u_max=100.0),
    Config("paper1, W = I, T = 0.1 s", "paper1", controller={"barrier_weights": _I, "period_s": 0.1},
           planner={"period_s": 0.1}),
    Config("paper1, W = I, T = 0.4 s", "paper1", controller={"barrier_weights": _I, "period_s": 0.4},
           planner={"period_s": 0.4}),
    Config("paper1, W = I, c = 0.02", "paper1", controller={"barrier_weights": _I, "c": 0.02}, planner={"c": 0.02}),
    Config("paper2 (defaults)", "paper2"),
    Config("paper2, W = I", "paper2", controller={"barrier_weights": _I}),
)
"""The configurations of docs/reproduction.md §7: the paper's scenarios as fxts runs them, with the
paper's own barrier (W = I), and one parameter changed at a time around it."""


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per configuration: how many period starts can reach ``C_i`` at all, how many admit some ``α``,
    and how many the ``α`` rules (MATLAB and paper) are inside for."""
    out = []
    for row in rows:
        alphas = np.asarray(row["alphas"])
        n = len(row["periods"])
        reach = sum(p["best_end_ratio_W"] <= 1.0 + 1e-6 for p in row["periods"])
        some = sum(any(p["alpha_ok"]) for p in row["periods"])
        inside = {}
        for name, a in row["alpha_rules"].items():
            j = int(np.argmin(np.abs(np.log(alphas / a))))
            inside[name] = sum(p["alpha_ok"][j] for p in row["periods"])
        okays = [alphas[np.asarray(p["alpha_ok"])] for p in row["periods"] if any(p["alpha_ok"])]
        out.append({"label": row["label"], "periods": n, "reach_C_i": reach, "some_alpha": some,
                    "rules_inside": inside, "alpha_range": [float(min(a.min() for a in okays)),
                                                            float(max(a.max() for a in okays))] if okays else None,
                    "best_end_ratio_W_median": float(np.median([p["best_end_ratio_W"] for p in row["periods"]]))})
    return out


def figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """One panel per configuration: per period (rows) the α (log axis) where the necessary
    conditions hold, the α rules as lines, and the best end error any input reaches."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    n = len(rows)
    cols = 2
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(13, 3.1 * ((n + cols - 1) // cols)), squeeze=False)
    for ax, row in zip(axes.ravel(), rows):
        alphas = np.asarray(row["alphas"])
        edges = np.sqrt(alphas[1:] * alphas[:-1])
        edges = np.r_[alphas[0] ** 2 / edges[0], edges, alphas[-1] ** 2 / edges[-1]]
        grid = np.array([[2.0 if ok else (1.0 if p["best_end_ratio_W"] <= 1 + 1e-6 else 0.0) for ok in p["alpha_ok"]]
                         for p in row["periods"]])
        i = np.array([p["i"] for p in row["periods"]])
        cmap = matplotlib.colors.ListedColormap(["#d9d9d9", "#fdd0a2", "tab:green"])
        ax.pcolormesh(edges, np.r_[i - 0.5, i[-1] + 0.5], grid, cmap=cmap, vmin=0, vmax=2, shading="flat")
        for (name, a), ls in zip(row["alpha_rules"].items(), ("--", ":")):
            ax.axvline(a, color="k", ls=ls, lw=1.2, label=f"α {name} rule = {a:.3g} /s")
        ax.axvline(row["alpha_used"], color="tab:blue", lw=1.0, alpha=0.7, label=f"α used = {row['alpha_used']:.3g} /s")
        ax.set_xscale("log")
        ax.set_xlabel("α [1/s]")
        ax.set_ylabel("period i")
        ax.set_title(row["label"], fontsize=9)
        ax.invert_yaxis()
        ax.legend(fontsize=6, loc="lower right", framealpha=0.6)
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    fig.suptitle("Where the fixed-time premises can hold, period by period (linear model, necessary conditions):\n"
                 "green: some input keeps V under the fixed-time envelope and reaches C_i by T; orange: C_i is "
                 "reachable by T but not under the envelope; grey: no input reaches C_i by T", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.965))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown(summary: list[dict[str, Any]]) -> str:
    lines = ["| configuration | periods | C_i reachable by T (any input) | some α admits the premises | "
             "α range [1/s] | MATLAB α inside | paper α inside | median best end error ‖e(T)‖_W / c |",
             "|---|---|---|---|---|---|---|---|"]
    for s in summary:
        rng = "—" if s["alpha_range"] is None else f"{s['alpha_range'][0]:.3g} … {s['alpha_range'][1]:.3g}"
        lines.append(f"| {s['label']} | {s['periods']} | {s['reach_C_i']} | {s['some_alpha']} | {rng} | "
                     f"{s['rules_inside']['matlab']} | {s['rules_inside']['paper']} | "
                     f"{s['best_end_ratio_W_median']:.3f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fxts_analysis.guarantee_region",
                                 description="Where the fixed-time guarantee can hold (docs/reproduction.md §7).")
    ap.add_argument("--out", type=Path, default=Path("runs/guarantee_region"), help="directory for the results")
    ap.add_argument("--figure", type=Path, default=None, help="also write the figure here (e.g. the docs' copy)")
    ap.add_argument("--from", dest="source", type=Path, default=None,
                    help="redraw from an earlier region.json instead of scanning (the scan takes about 10 min)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = json.loads(args.source.read_text())["rows"] if args.source else scan(DEFAULT_CONFIGS)
    summary = summarise(rows)
    (args.out / "region.json").write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    (args.out / "region.md").write_text(markdown(summary) + "\n")
    fig = figure(rows, args.out / "region.png")
    if args.figure is not None:
        figure(rows, args.figure)
    print(markdown(summary))
    print(f"[region] {args.out / 'region.json'}, {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
