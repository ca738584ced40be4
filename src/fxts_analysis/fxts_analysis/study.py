"""Studies: parameter sets (a list or a grid) x cases (scenario, initial condition, length), one table.

A study file (YAML, e.g. ``studies/sensitivity.yaml``)::

    name: sensitivity                 # the output directory's and the figures' name
    description: one knob at a time around the defaults
    cases:                            # what every parameter set runs
      - {name: sc1, scenario: paper1, duration_s: 5.0, metrics: [max_dist_ratio, first_mpc_infeasible_period]}
      - {name: sc2, scenario: paper2, duration_s: 1.0, x0: [-1.0, 0.0, 0.495, 0.3]}
    sets:                             # a list of parameter sets ...
      - {label: defaults}
      - {label: "w_delta = 1e-4", controller: {w_delta: 1.0e-4}}
    grid:                             # ... or every combination (not both)
      controller.w_delta: [1.0e-4, 1.0e-2]

A set changes fields of the controller (``ControllerSettings`` and ``FxtParams``), the planner
(``MpcSettings``) or the plant (``dt``, ``u_max``, its realism) over each case's scenario
(:func:`fxts_analysis.sweep.loop_settings`); a case may set the controller ``mode``. Everything is
checked before anything runs: an unknown key is one line naming the nearest known one. The runs go
through :mod:`fxts_analysis.engine` (local cluster or ``--scheduler``, resumable) and give
``study.csv`` (one row per set and case), ``study.md`` (one row per set), ``study.json`` and the
figures ``study.png`` (each set's worst period) and ``study_periods.png`` (every period).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fxts_controller.controller import ControllerSettings
from fxts_controller.fxt_params import FxtParams
from fxts_planner.mpc import MpcSettings
from segway_sim.realism import FIELDS as REALISM_FIELDS

from fxts_analysis.closed_loop import LoopSettings, run_closed_loop
from fxts_analysis.engine import RESULTS_FILE, EngineError, Progress, add_options, loop_choice, run_cli
from fxts_analysis.helpfmt import DefaultsHelp
from fxts_analysis.scenarios import nearest
from fxts_analysis.sweep import judge, loop_settings, outcome, planner_for
from fxts_analysis.yamlfile import read_yaml
from fxts_ros.numbers import is_number, number_text

__all__ = ["METRICS", "Study", "StudyError", "load", "main", "run_case"]

TOP_KEYS = ("name", "description", "cases", "sets", "grid")
CASE_KEYS = ("name", "scenario", "duration_s", "x0", "mode", "metrics")
SET_KEYS = ("label", "controller", "planner", "plant")
SECTIONS = {
    "controller": tuple(sorted({f.name for f in dataclasses.fields(ControllerSettings)} - {"fxt", "mode"}
                               | {f.name for f in dataclasses.fields(FxtParams)})),
    "planner": tuple(sorted(f.name for f in dataclasses.fields(MpcSettings))),
    "plant": ("dt", "u_max", *REALISM_FIELDS),
}
METRICS = {
    "max_dist_ratio": "max ratio",
    "ratio_1T": "ratio at 1T",
    "first_mpc_infeasible_period": "MPC infeasible at",
    "in_XT_and_feasible_1T": "x(T) in X_T & MPC at 1T",
    "theta_1T": "theta(T)",
    "periodic_safety": "periodically safe",
    "max_abs_u": "max |u| [V]",
    "outcome": "outcome",
}
"""Per-case results a table can show (key: column title); every one is in study.csv."""
DEFAULT_METRICS = ("max_dist_ratio", "first_mpc_infeasible_period", "in_XT_and_feasible_1T")


class StudyError(ValueError):
    """The study file is invalid; the message is one line naming what to change."""


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    metrics: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Study:
    """A validated study: its parameter sets' labels, its cases and the settings of every run."""

    name: str
    description: str
    labels: tuple[str, ...]
    cases: tuple[Case, ...]
    settings: dict[tuple[str, str], LoopSettings]
    """``(label, case name)`` -> the closed loop that runs."""
    source: str


def _mapping(value: Any, where: str, known: Sequence[str], source: str, *, known_text: str = "") -> dict[str, Any]:
    """``value`` if it is a mapping with only ``known`` keys (``where`` names it; empty: the file itself)."""
    known_text = known_text or ", ".join(known)
    if not isinstance(value, dict):
        msg = f"{where or 'the study file'} in {source!r} must be a mapping (keys: {known_text})"
        raise StudyError(msg)
    for key in value:
        if key not in known:
            name = f"{where}.{key}" if where else str(key)
            msg = f"unknown key {name} in {source!r}{nearest(key, known)}: known are {known_text}"
            raise StudyError(msg)
    return value


def _finite(value: Any, where: str, source: str) -> None:
    """Refuse a non-finite number (alone or in a list) with its name."""
    for x in value if isinstance(value, list) else [value]:
        if is_number(x) and not math.isfinite(x):
            msg = f"{where} in {source!r} must be finite, got {number_text(float(x))}"
            raise StudyError(msg)


def _sets(doc: dict[str, Any], source: str) -> list[dict[str, Any]]:
    if ("sets" in doc) == ("grid" in doc):
        msg = f"{source!r} needs either sets (a list of parameter sets) or grid (values to combine), not both"
        raise StudyError(msg)
    if "sets" in doc:
        if not isinstance(doc["sets"], list) or not doc["sets"]:
            msg = f"sets in {source!r} must be a non-empty list of parameter sets"
            raise StudyError(msg)
        sets = [_mapping(s, f"sets[{i}]", SET_KEYS, source) for i, s in enumerate(doc["sets"])]
        for i, s in enumerate(sets):
            s.setdefault("label", f"set {i}")
        return sets
    grid = _mapping(doc["grid"], "grid", [f"{sec}.{k}" for sec, keys in SECTIONS.items() for k in keys], source,
                    known_text="controller.FIELD, planner.FIELD and plant.FIELD (the fields a set may change)")
    if not grid or not all(isinstance(v, list) and v for v in grid.values()):
        msg = f"grid in {source!r} must map SECTION.FIELD (e.g. controller.w_delta) to non-empty lists of values"
        raise StudyError(msg)
    sets = []
    for combo in itertools.product(*grid.values()):
        s: dict[str, Any] = {"label": ", ".join(f"{k}={v}" for k, v in zip(grid, combo, strict=True))}
        for key, value in zip(grid, combo, strict=True):
            sec, _, field = key.partition(".")
            s.setdefault(sec, {})[field] = value
        sets.append(s)
    return sets


def load(path: Path) -> Study:
    """Read and validate a study file; every run's settings are built (and checked) here. Raises StudyError."""
    source = str(path)
    doc = read_yaml(path, "study", StudyError)  # numbers in every written form: 1e-4 is one
    doc = _mapping(doc, "", TOP_KEYS, source)
    cases_doc = doc.get("cases")
    if not isinstance(cases_doc, list) or not cases_doc:
        msg = f"cases in {source!r} must be a non-empty list (each: name, scenario and optionally x0, duration_s, mode)"
        raise StudyError(msg)
    sets = _sets(doc, source)
    for i, s in enumerate(sets):
        for sec in SECTIONS:
            for key, value in _mapping(s.get(sec, {}), f"sets[{i}].{sec}", SECTIONS[sec], source).items():
                _finite(value, f"{sec}.{key} of set {s['label']!r}", source)
    labels = [str(s["label"]) for s in sets]
    cases: list[Case] = []
    settings: dict[tuple[str, str], LoopSettings] = {}
    for j, c in enumerate(cases_doc):
        c = _mapping(c, f"cases[{j}]", CASE_KEYS, source)
        if "scenario" not in c:
            msg = f"cases[{j}] in {source!r} needs a scenario (paper1, paper2, robust1, robust2 or a file)"
            raise StudyError(msg)
        scenario = str(c["scenario"])
        if scenario.endswith((".yaml", ".yml")):
            scenario = str(path.parent / scenario)
        metrics = tuple(c.get("metrics", DEFAULT_METRICS))
        for m in metrics:
            if m not in METRICS:
                msg = f"unknown metric {m!r} in cases[{j}].metrics of {source!r}{nearest(m, METRICS)}: known are {', '.join(METRICS)}"
                raise StudyError(msg)
        case = Case(name=str(c.get("name", scenario)), metrics=metrics)
        cases.append(case)
        for s, label in zip(sets, labels, strict=True):
            try:
                ls = loop_settings(scenario, mode=c.get("mode"), x0=c.get("x0"), duration_s=c.get("duration_s"),
                                   controller=s.get("controller"), planner=s.get("planner"))
                plant = {k: (tuple(v) if isinstance(v, list) else v) for k, v in s.get("plant", {}).items()}
                ls = dataclasses.replace(ls, plant=dataclasses.replace(ls.plant, **plant))
                settings[(label, case.name)] = ls.validate()
            except (ValueError, TypeError) as exc:
                text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                msg = f"set {label!r}, case {case.name!r} of {source!r}: {text}"
                raise StudyError(msg) from None
    for kind, names in (("set labels", labels), ("case names", [c.name for c in cases])):
        if len(set(names)) < len(names):
            msg = f"the {kind} of {source!r} must be distinct, got {names}"
            raise StudyError(msg)
    return Study(name=str(doc.get("name", path.stem)), description=str(doc.get("description", "")),
                 labels=tuple(labels), cases=tuple(cases), settings=settings, source=source)


def run_case(compiled: bool | None, settings: LoopSettings) -> dict[str, Any]:
    """One run of a study (on a worker): every metric of :data:`METRICS`, and the per-period ratios."""
    r = run_closed_loop(settings, planner=planner_for(settings.planner), compiled=compiled)
    v = judge(r)
    c = settings.planner.c
    first = v.periods[0] if v.periods else None
    feasible_1t = next((p.feasible for p in r.plans if p.i == 1), None)
    return {
        "max_dist_ratio": v.max_dist_ratio,
        "ratio_1T": first.dist_to_target / c if first else None,
        "first_mpc_infeasible_period": v.first_mpc_infeasible_period,
        "in_XT_and_feasible_1T": bool(first and first.x_in_XT and feasible_1t),
        "theta_1T": float(r.x[settings.steps_per_period, 2]) if first else None,
        "periodic_safety": v.periodic_safety,
        "max_abs_u": v.max_abs_u,
        "outcome": outcome(v),
        "ratios": [p.dist_to_target / c for p in v.periods],
        "infeasible_periods": [p.i for p in r.plans if not p.feasible],
    }


def _cell(metric: str, value: Any) -> str:
    if value is None:
        return "never" if metric == "first_mpc_infeasible_period" else "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if metric == "theta_1T":
        return f"{value:.4f}"
    if isinstance(value, float):
        return f"{value:.2f}" if metric == "max_abs_u" else f"{value:.3f}"
    return str(value)


def _write_tables(study: Study, results: dict[tuple[str, str], dict[str, Any]], out: Path) -> None:
    with (out / "study.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["set", "case", *METRICS])
        for label in study.labels:
            for case in study.cases:
                res = results[(label, case.name)]
                w.writerow([label, case.name, *("" if res[m] is None else res[m] for m in METRICS)])
    head = ["set", *(f"{case.name} {METRICS[m]}" for case in study.cases for m in case.metrics)]
    lines = [f"# {study.name}", "", study.description, "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for label in study.labels:
        cells = [_cell(m, results[(label, case.name)][m]) for case in study.cases for m in case.metrics]
        lines.append("| " + " | ".join([label, *cells]) + " |")
    (out / "study.md").write_text("\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None, *, prog: str = "study") -> int:
    """CLI: ``study FILE.yaml [--out DIR] [--workers N | --scheduler ADDRESS] [--loop auto|compiled|python]``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0], formatter_class=DefaultsHelp)
    ap.add_argument("file", type=Path, help="the study file (YAML), e.g. studies/sensitivity.yaml")
    ap.add_argument("--out", type=Path, default=None,
                    help=f"where study.csv, study.md, study.json, the figures and {RESULTS_FILE} go "
                         "(default: runs/study/NAME, NAME the study's)")
    add_options(ap)
    args = ap.parse_args(list(argv) if argv is not None else None)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    try:
        study = load(args.file)
        compiled = loop_choice(args.loop, [ls.controller for ls in study.settings.values()])
    except (StudyError, EngineError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    args.out = args.out or Path("runs/study") / study.name
    keys = [(label, case.name) for label in study.labels for case in study.cases]
    digest = hashlib.sha256(json.dumps([[*k, dataclasses.asdict(study.settings[k])] for k in keys]).encode())
    print(f"[study] {study.name}: {len(study.labels)} parameter sets x {len(study.cases)} cases = {len(keys)} runs",
          file=sys.stderr, flush=True)
    results = run_cli(run_case, [(list(k), study.settings[k]) for k in keys], shared=compiled, args=args,
                      identity={"command": "study", "name": study.name, "settings_sha256": digest.hexdigest()},
                      progress=Progress("study", _so_far), prog=prog)
    if isinstance(results, int):
        return results
    by_key = dict(zip(keys, results, strict=True))
    _write_tables(study, by_key, args.out)
    (args.out / "study.json").write_text(json.dumps(
        {"name": study.name, "description": study.description, "source": study.source,
         "runs": [{"set": k[0], "case": k[1], **by_key[k]} for k in keys]}, indent=1))
    from fxts_analysis.study_plots import plot_periods, plot_worst  # noqa: PLC0415 - matplotlib, only here

    plot_worst(study.name, study.labels, [c.name for c in study.cases], by_key, args.out / "study.png")
    plot_periods(study.name, study.labels, [c.name for c in study.cases], by_key, args.out / "study_periods.png")
    print(f"[study] wrote {', '.join(str(args.out / f) for f in ('study.csv', 'study.md', 'study.json', 'study.png', 'study_periods.png'))}",
          flush=True)
    return 0


def _so_far(done: list[dict[str, Any]]) -> str:
    lost = sum(r["first_mpc_infeasible_period"] is not None for r in done)
    return f"MPC infeasible at some period in {lost} of them"
