"""Periodic safety over many initial conditions: the closed loop from a seeded sample of X_T.

For each controller mode the whole stack (:func:`fxts_analysis.closed_loop.run_closed_loop`) runs
from the same initial conditions, drawn uniformly from a stated sub-box of ``X_T`` and kept
only when the planner is feasible at ``t = 0`` (the paper's standing assumption); the rejected
draws are counted and reported. The scenario's numbers come from its parameter file
(``config/<name>.yaml`` via :mod:`fxts_analysis.scenarios`), the controller tuning from the
controller's defaults. The runs go through :mod:`fxts_analysis.engine` (Dask distributed: a local
cluster, or a running one with ``--scheduler``), each result kept in ``points.jsonl`` as it
arrives, so a killed sweep resumes. Results: ``sweep.json`` and ``sweep.png`` (initial conditions
in the p-theta plane coloured by outcome, one panel per mode).

Outcomes of a run (first match):

* ``safe``: periodically safe for every period (``||x(iT) - z_i|| <= c``, ``x(iT) in X_T``,
  ``x(t) in X``, ``|u| <= u_max``), the paper's claim;
* ``left_X``: ``x(t)`` left the safe set ``X = X_T (+) D``;
* ``mpc_infeasible``: the planner was infeasible at some ``iT``;
* ``not_periodically_safe``: planner feasible and ``x`` in ``X`` throughout, but some period broke
  another condition of ``safe`` (``||x(iT) - z_i|| > c``, ``x(iT)`` not in ``X_T`` or ``|u| > u_max``).
  Called ``ratio_gt_1`` in sweep.json before, which named only the first of the three.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fxts_controller.controller import ControllerSettings
from fxts_controller.fxt_params import FxtParams
from fxts_planner.mpc import MpcPlanner, MpcSettings
from segway_sim.model import linearization
from segway_sim.realism import FIELDS as REALISM_FIELDS
from segway_sim.settings import PlantSettings

from fxts_analysis.chattering import chattering
from fxts_analysis.closed_loop import LoopResult, LoopSettings, run_closed_loop
from fxts_analysis.engine import RESULTS_FILE, EngineError, Progress, add_options, loop_choice, run_cli
from fxts_analysis.helpfmt import DefaultsHelp
from fxts_analysis.safety import SafetyVerdict, verdict

__all__ = ["OUTCOMES", "judge", "loop_settings", "main", "planner_for", "run_point", "sample_initial_conditions"]

OUTCOMES = ("safe", "not_periodically_safe", "mpc_infeasible", "left_X")
_COLOURS = {"safe": "tab:green", "not_periodically_safe": "tab:orange", "mpc_infeasible": "tab:red", "left_X": "black"}

# Fraction of each X_T half-width sampled (p, v, theta, omega): a sub-box around the origin where
# the paper's 25-step MPC is usually feasible at t = 0 (|v| <= 0.5 m/s and |omega| <= 1 rad/s
# keep the reference's first move within d - c); the remaining infeasible draws are rejected.
SWEEP_LINE_EVERY_S = 5.0
"""Off a terminal, at most one progress line per this many seconds."""
DEFAULT_SUB_BOX = (0.2, 0.1, 0.8, 0.1 / math.pi)


_PLANNER_RENAMES = {"r_weight": "r"}
_NODE_ONLY = {"lockstep", "reference_timeout_s", "expected_subscribers", "start_timeout_s"}


def loop_settings(scenario: str = "paper1", *, mode: str | None = None, x0: Sequence[float] | None = None,
                  duration_s: float | None = None, controller: dict[str, Any] | None = None,
                  planner: dict[str, Any] | None = None, plant: dict[str, Any] | None = None) -> LoopSettings:
    """The closed-loop settings of a scenario file (``paper1``, ``paper2`` or a path).

    The paper's numbers live in the scenario's YAML only; ``controller`` overrides fields of
    :class:`ControllerSettings` or :class:`FxtParams` by name (e.g. ``{"alpha_rule": "paper"}``),
    ``planner`` fields of :class:`MpcSettings` (e.g. ``{"reset_weight": 100.0}``), ``plant`` the plant's
    realism (``segway_sim.realism.FIELDS`` by their parameter names, e.g. ``{"input_delay_s": 5e-4}``).
    """
    from fxts_analysis.scenarios import load  # yaml and the parameter tables, only when needed

    sc = load(scenario)
    sim = dict(sc.params["segway_sim"])
    plan = dict(sc.params["fxts_planner"])
    ctl = dict(sc.params["fxts_controller"])
    unknown_plant = set(plant or {}) - set(REALISM_FIELDS)
    if unknown_plant:
        msg = f"unknown plant setting(s) {sorted(unknown_plant)} (the realism parameters: {', '.join(REALISM_FIELDS)})"
        raise ValueError(msg)
    real = {k: v for k, v in {**sim, **(plant or {})}.items() if k in REALISM_FIELDS}
    plant_s = PlantSettings.from_mapping({"x0": x0 if x0 is not None else sim["x0"],
                                          "dt": float(sim.get("dt", PlantSettings.dt)),
                                          "u_max": float(sim.get("u_max", PlantSettings.u_max)), **real})
    mpc_fields = {f.name for f in dataclasses.fields(MpcSettings)}
    unknown_plan = set(planner or {}) - mpc_fields
    if unknown_plan:
        msg = f"unknown planner setting(s) {sorted(unknown_plan)}"
        raise ValueError(msg)
    # ROS parameter names that differ from the settings' field names, and parameters that only
    # concern the node (its pacing), not the mathematics the loop runs.
    plan = {_PLANNER_RENAMES.get(k, k): v for k, v in plan.items() if k not in _NODE_ONLY}
    stray = set(plan) - mpc_fields
    if stray:
        msg = f"fxts_planner parameter(s) {sorted(stray)} of {scenario!r} have no MpcSettings field"
        raise ValueError(msg)
    plan_kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in plan.items()}
    if plan_kw.get("reset_radius") == 0.0:
        plan_kw["reset_radius"] = None  # the node's parameter: 0 means "= c" (a ROS parameter cannot be None)
    planner_s = MpcSettings(**{**plan_kw, **(planner or {})})
    fxt_fields = {f.name for f in dataclasses.fields(FxtParams)}
    ctl_fields = {f.name for f in dataclasses.fields(ControllerSettings)} - {"fxt"}
    ctl = {k: v for k, v in ctl.items() if k not in _NODE_ONLY}
    stray = set(ctl) - fxt_fields - ctl_fields
    if stray:
        msg = f"fxts_controller parameter(s) {sorted(stray)} of {scenario!r} have no settings field"
        raise ValueError(msg)
    over = dict(controller or {})
    fxt_kw = {k: v for k, v in {**ctl, **over}.items() if k in fxt_fields}
    ctl_kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in {**ctl, **over}.items() if k in ctl_fields}
    unknown = set(over) - fxt_fields - ctl_fields
    if unknown:
        msg = f"unknown controller setting(s) {sorted(unknown)}"
        raise ValueError(msg)
    if mode is not None:
        ctl_kw["mode"] = mode
    controller_s = ControllerSettings(fxt=FxtParams(**fxt_kw), **ctl_kw)
    return LoopSettings(plant=plant_s, controller=controller_s, planner=planner_s,
                        duration_s=float(duration_s if duration_s is not None else sc.duration_s))


def judge(result: LoopResult) -> SafetyVerdict:
    """The shared verdict (:func:`fxts_analysis.safety.verdict`) of a closed-loop run."""
    s = result.settings
    idx = np.arange(0, len(result.t), s.steps_per_period)
    return verdict(
        boundary_t=result.t[idx], boundary_x=result.x[idx],
        targets={p.i: p.z_target for p in result.plans}, feasible={p.i: p.feasible for p in result.plans},
        x_all=result.x, u_all=result.u, x_t_bounds=s.planner.x_t_bounds, c=s.planner.c, d=s.planner.d,
        u_max=s.plant.u_max,
    )


def outcome(v: SafetyVerdict) -> str:
    """One of :data:`OUTCOMES` (see the module docstring)."""
    if v.periodic_safety and v.first_mpc_infeasible_period is None:
        return "safe"
    if v.left_safe_set:
        return "left_X"
    if v.first_mpc_infeasible_period is not None:
        return "mpc_infeasible"
    return "not_periodically_safe"


def sample_initial_conditions(settings: LoopSettings, *, n: int, seed: int,
                              sub_box: Sequence[float] = DEFAULT_SUB_BOX) -> tuple[np.ndarray, int]:
    """``n`` states uniform in ``|x_j| <= sub_box_j * X_T_j`` with a feasible plan at ``t = 0``.

    Returns the states (shape ``(n, 4)``) and the number of rejected (infeasible) draws.
    """
    rng = np.random.default_rng(seed)
    half = np.asarray(sub_box) * np.asarray(settings.planner.x_t_bounds)
    a, b = linearization()
    planner = MpcPlanner(settings.planner, a, b)
    out: list[np.ndarray] = []
    rejected = 0
    while len(out) < n:
        x = rng.uniform(-half, half)
        planner.reset()
        if planner.solve(x).feasible:
            out.append(x)
        else:
            rejected += 1
        if rejected > 50 * n:
            msg = "fewer than 2 % of the draws have a feasible plan at t = 0: shrink the sub-box"
            raise RuntimeError(msg)
    return np.array(out), rejected


_PLANNERS: dict[MpcSettings, MpcPlanner] = {}


def planner_for(settings: MpcSettings) -> MpcPlanner:
    """One planner per worker process and settings: its Clarabel problem is built once and re-solved."""
    if settings not in _PLANNERS:
        a, b = linearization()
        _PLANNERS[settings] = MpcPlanner(settings, a, b)
    return _PLANNERS[settings]


def run_point(shared: tuple[LoopSettings, bool | None], job: tuple[int, str, Sequence[float]]) -> dict[str, Any]:
    """One run of the sweep (on a worker): ``shared = (base settings, compiled)``, ``job = (index, mode, x0)``."""
    base, compiled = shared
    i, mode, x0 = job
    s = dataclasses.replace(base, plant=dataclasses.replace(base.plant, x0=tuple(float(v) for v in x0)),
                            controller=dataclasses.replace(base.controller, mode=mode))
    r = run_closed_loop(s, planner=planner_for(s.planner), compiled=compiled)
    v = judge(r)
    chat = chattering(u_l=r.u_l, u=r.u, steps_per_period=s.steps_per_period)
    c = s.planner.c
    return {
        "index": i, "mode": mode, "x0": [float(v) for v in x0], "outcome": outcome(v),
        "periodic_safety": v.periodic_safety, "max_dist_ratio": v.max_dist_ratio,
        "ratios": [p.dist_to_target / c for p in v.periods],
        "first_mpc_infeasible_period": v.first_mpc_infeasible_period,
        "left_safe_set": v.left_safe_set, "max_abs_u": v.max_abs_u,
        "max_sign_changes_per_period": chat.max_sign_changes,
        "max_total_variation_per_period": chat.max_total_variation,
    }


def _plot(runs: list[dict[str, Any]], modes: Sequence[str], path: Path, title: str, bounds: Sequence[float],
          sub_box: Sequence[float]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(modes), figsize=(6.0 * len(modes), 5.0), sharey=True, squeeze=False)
    for ax, mode in zip(axes[0], modes, strict=True):
        mine = [r for r in runs if r["mode"] == mode]
        for name in OUTCOMES:
            pts = np.array([r["x0"] for r in mine if r["outcome"] == name]).reshape(-1, 4)
            frac = len(pts) / max(len(mine), 1)
            ax.scatter(pts[:, 0], pts[:, 2], s=18, c=_COLOURS[name], label=f"{name} ({frac:.0%})",
                       edgecolors="none" if name != "safe" else "darkgreen")
        ax.set_xlim(-sub_box[0] * bounds[0] * 1.05, sub_box[0] * bounds[0] * 1.05)
        ax.set_ylim(-sub_box[2] * bounds[2] * 1.05, sub_box[2] * bounds[2] * 1.05)
        ax.axhline(bounds[2], color="grey", lw=0.8)
        ax.axhline(-bounds[2], color="grey", lw=0.8)
        ax.set_xlabel("p(0) [m]")
        ax.set_title(f"{mode}: {len(mine)} runs")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=9, frameon=False)
    axes[0][0].set_ylabel("theta(0) [rad]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None, *, prog: str = "sweep") -> int:
    """CLI: ``sweep [--scenario paper1] [--n 200] [--seed 0] [--modes fxt exponential] [--out DIR]``.

    Also ``launch.py sweep ...``. Progress goes to stderr: a bar on a terminal, otherwise a line
    ``[sweep] k / M runs ...`` at most every 5 s of wall time and once at the end; the result lines to
    stdout.
    """
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0],
                                 formatter_class=DefaultsHelp)
    ap.add_argument("--scenario", default="paper1", help="built-in scenario name or a .yaml path")
    ap.add_argument("--n", type=int, default=200, help="initial conditions per mode")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sample (the same seed, the same points)")
    ap.add_argument("--modes", nargs="+", default=["fxt", "exponential"], choices=["fxt", "exponential", "off"],
                    help="controller modes to run each point with")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--sub-box", type=float, nargs=4, default=list(DEFAULT_SUB_BOX), metavar=("P", "V", "TH", "OM"),
                    help="fractions of the X_T half-widths to sample (default: "
                         + " ".join(f"{v:.4g}" for v in DEFAULT_SUB_BOX) + ")")
    add_options(ap)
    ap.add_argument("--out", type=Path, default=Path("runs/sweep"),
                    help=f"where sweep.json, sweep.png and the per-run results ({RESULTS_FILE}) go "
                         "(runs/ is ignored by git)")
    args = ap.parse_args(list(argv) if argv is not None else None)
    if args.n < 1 or args.workers < 1:
        ap.error("--n and --workers must be >= 1")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        print(f"{prog}: --duration must be a positive, finite number of simulated seconds, got {args.duration:g}",
              file=sys.stderr)
        return 2
    if not all(0.0 <= f <= 1.0 for f in args.sub_box):
        print(f"{prog}: --sub-box takes fractions of the X_T half-widths, each in [0, 1], got "
              f"{' '.join(f'{f:g}' for f in args.sub_box)}", file=sys.stderr)
        return 2
    try:
        base = loop_settings(args.scenario, duration_s=args.duration)
        compiled = loop_choice(args.loop, [base.controller])
    except (OSError, ValueError, EngineError) as exc:  # unknown scenario, bad file, invalid settings
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    print(f"[sweep] {args.scenario}: drawing {args.n} initial conditions (seed {args.seed}) with a feasible plan "
          "at t = 0", file=sys.stderr, flush=True)
    x0s, rejected = sample_initial_conditions(base, n=args.n, seed=args.seed, sub_box=args.sub_box)
    jobs = [(i, m, tuple(float(v) for v in x)) for m in args.modes for i, x in enumerate(x0s)]
    where = f"the Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local workers"
    print(f"[sweep] {args.scenario}: {args.n} initial conditions ({rejected} infeasible draws rejected), "
          f"modes {', '.join(args.modes)}, {len(jobs)} runs of {base.duration_s:g} s on {where}",
          file=sys.stderr, flush=True)

    def so_far(runs: list[dict[str, Any]]) -> str:
        safe = {m: sum(r["outcome"] == "safe" for r in runs if r["mode"] == m) for m in args.modes}
        return "periodically safe so far: " + ", ".join(f"{m} {n}" for m, n in safe.items())

    identity = {"command": "sweep", "settings": dataclasses.asdict(base), "seed": args.seed, "n": args.n,
                "modes": args.modes, "sub_box": list(args.sub_box)}
    progress = Progress("sweep", so_far, line_every_s=SWEEP_LINE_EVERY_S)
    runs = run_cli(run_point, [((m, i), (i, m, x)) for i, m, x in jobs], shared=(base, compiled),
                   args=args, identity=identity, progress=progress, prog=prog)
    if isinstance(runs, int):
        return runs
    runs.sort(key=lambda r: (args.modes.index(r["mode"]), r["index"]))
    summary: dict[str, Any] = {}
    for m in args.modes:
        mine = [r for r in runs if r["mode"] == m]
        ratios = np.array([r["max_dist_ratio"] for r in mine])
        summary[m] = {
            "n": len(mine),
            "fraction_safe": sum(r["outcome"] == "safe" for r in mine) / len(mine),
            "fractions": {o: sum(r["outcome"] == o for r in mine) / len(mine) for o in OUTCOMES},
            "fraction_mpc_feasible_throughout": sum(r["first_mpc_infeasible_period"] is None for r in mine) / len(mine),
            "max_dist_ratio_median": float(np.median(ratios)),
            "max_dist_ratio_p90": float(np.quantile(ratios, 0.9)),
            # Chattering (fxts_analysis.chattering): the worst period of each run, then its median / max over runs.
            "max_sign_changes_median": float(np.median([r["max_sign_changes_per_period"] for r in mine])),
            "max_sign_changes_max": int(max(r["max_sign_changes_per_period"] for r in mine)),
            "max_total_variation_median": float(np.median([r["max_total_variation_per_period"] for r in mine])),
        }
    args.out.mkdir(parents=True, exist_ok=True)
    s = base
    doc = {
        "scenario": args.scenario, "seed": args.seed, "n": args.n, "rejected_infeasible_draws": rejected,
        "sampling": {"distribution": "uniform, rejected unless the MPC is feasible at t = 0",
                     "half_widths": [float(h) for h in np.asarray(args.sub_box) * np.asarray(s.planner.x_t_bounds)]},
        "periods": round(s.duration_s / s.planner.period_s), "c": s.planner.c, "d": s.planner.d,
        "controller": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in dataclasses.asdict(s.controller).items() if k not in ("mode", "fxt")},
        "fxt": dataclasses.asdict(s.controller.fxt),
        "summary": summary, "runs": runs,
    }
    (args.out / "sweep.json").write_text(json.dumps(doc, indent=1))
    box = ", ".join(f"|{name}| ≤ {h:.3g}" for name, h in zip(("p", "ṗ", "θ", "θ̇"), doc["sampling"]["half_widths"]))
    title = (f"{args.scenario}: {args.n} initial conditions uniform in {box} (MPC feasible at t = 0), "
             f"{doc['periods']} periods; outcome coloured")
    _plot(runs, args.modes, args.out / "sweep.png", title, s.planner.x_t_bounds, args.sub_box)
    for m in args.modes:
        print(f"[sweep] {m}: periodically safe {summary[m]['fraction_safe']:.1%}, MPC feasible throughout "
              f"{summary[m]['fraction_mpc_feasible_throughout']:.1%}, median max ratio "
              f"{summary[m]['max_dist_ratio_median']:.2f}, sign changes of u_l per period (worst period, median "
              f"over runs) {summary[m]['max_sign_changes_median']:g}", flush=True)
    print(f"[sweep] wrote {args.out / 'sweep.json'} and {args.out / 'sweep.png'}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
