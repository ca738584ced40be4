"""After a run: its recording repaired if need be, summarised, judged, plotted and reported."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from fxts_analysis.scenarios import Numbers

__all__ = ["mark_partial", "remake_report", "repair_in_place", "say", "summary_after_repair", "verdict_line",
           "write_outputs", "write_summary"]


def say(text: str) -> None:
    print(f"[launch] {text}", flush=True)


def repair_in_place(bag: Path) -> bool:
    """Rebuild an unfinalised ``bag`` (the recorder died); the original stays as ``.damaged``."""
    from fxts_bag import repair  # noqa: PLC0415

    damaged = bag.with_name(bag.name + ".damaged")
    os.replace(bag, damaged)
    try:
        result = repair.repair(damaged, bag)
    except (repair.RepairError, OSError) as exc:
        say(f"could not repair {bag}: {exc}")
        bag.unlink(missing_ok=True)
        return False
    say(f"repaired {bag}: {result.messages} messages in {result.chunks} complete chunks recovered "
        f"(original kept as {damaged})")
    return True


def summary_after_repair(bag: Path) -> None:
    """After ``launch.py repair``: a run directory whose run never wrote its ``summary.json`` gets
    one, from the repaired ``bag`` and the directory's ``params.yaml``."""
    run_dir = bag.parent
    params, summary_path = run_dir / "params.yaml", run_dir / "summary.json"
    if not params.is_file() or summary_path.exists():
        return
    from fxts_analysis import scenarios, summary  # noqa: PLC0415
    from fxts_analysis.guarantee import Premises  # noqa: PLC0415

    numbers = scenarios.load(str(params)).numbers()
    result = summary.summarize(bag, numbers, aborted=NOT_FINISHED, namespace=run_namespace(run_dir),
                               premises=Premises.for_run(run_dir, numbers))
    write_summary(run_dir, mark_partial(result, numbers))
    print(f"[repair] summary: {summary_path}; `launch.py report {run_dir}` makes its report and figures")


NOT_FINISHED = "the run did not finish; summary written from the recording by launch.py repair"


def mark_partial(result: dict[str, Any], numbers: Numbers) -> dict[str, Any]:
    """``result`` (a summary) saying whether the run is partial: one that stopped early
    (``aborted``) gets no verdict (``periodic_safety`` null; what its completed periods showed is
    ``periodic_safety_so_far``) and says where it stopped (``stopped_at_s``, of ``duration_s``)."""
    partial = result.get("aborted") is not None
    out = dict(result)
    out["partial"] = partial
    out["duration_s"] = numbers.duration_s
    out["stopped_at_s"] = result.get("sim_time_s") if partial else None
    if partial and "periodic_safety_so_far" not in result:
        out["periodic_safety_so_far"] = result.get("periodic_safety")
        out["periodic_safety"] = None
    return out


def verdict_line(result: dict[str, Any]) -> str:
    """The verdict as the launcher prints it (for a partial run: where it stopped, and no verdict)."""
    from fxts_analysis import report  # noqa: PLC0415

    partial = report.partial_text(result)
    if partial:
        head = f"none (partial run: {partial}); so far,"
    elif result["periodic_safety"] is None:
        head = "none (no completed period: the run is shorter than one period T);"
    else:
        head = report.verdict_text(result["periodic_safety"]) + ";"
    line = (f"verdict: {head} max ‖x(iT) − z_i‖/c {report.number(result['max_dist_ratio'])}, max |u| "
            f"{report.number(result['max_abs_u'])} V, left X: {report.yes_no(result['left_safe_set'])}, "
            f"{report.first_infeasible_text(result['first_mpc_infeasible_period'])}")
    wall = result.get("wall_clock") or {}
    if wall.get("kept_wall_clock") is False:
        line += f"\n[launch] realtime not kept: {report.wall_clock_text(wall)}"
    return line


def run_namespace(run_dir: Path) -> str:
    """The namespace a run ran under, read back from its ``recorder.yaml`` (the section names the
    recorder, ``/ns/fxts_recorder``); ``/`` when it has none."""
    import yaml  # noqa: PLC0415

    try:
        sections = yaml.safe_load((run_dir / "recorder.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        return "/"
    key = next(iter(sections), "fxts_recorder") if isinstance(sections, dict) else "fxts_recorder"
    return key.rsplit("/", 1)[0] or "/" if "/" in str(key) else "/"


def write_summary(out: Path, result: dict[str, Any]) -> None:
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, out / "summary.json")


def write_outputs(bag: Path, out: Path, numbers: Numbers, *, wall_time_s: float, plots: bool,
                  aborted: str | None, composition: dict[str, list[str]], namespace: str = "/",
                  stats: Any = None) -> None:
    """``summary.json`` of the finalised ``bag``, the verdict on stdout, and (``plots``) the figures
    and ``report.md``; the run's nodes were under ``namespace``. ``stats``: the
    :class:`fxts_analysis.period_stats.RunStats` a node accumulated during the run (None: from the bag)."""
    from fxts_analysis import outputs, report  # noqa: PLC0415 - numpy only after the run

    result = outputs.summary_of_run(bag, out, numbers, wall_time_s=wall_time_s, aborted=aborted,
                                    composition=composition, namespace=namespace, stats=stats)
    result = mark_partial(result, numbers)
    write_summary(out, result)
    say(f"bag:     {bag}")
    say(f"summary: {out / 'summary.json'}")
    say(verdict_line(result))
    say(f"guarantee: {report.guarantee_text(result)}")
    if result["commands_without_reference"]:
        say(f"WARNING: {result['commands_without_reference']:,} commands were sent with u = 0 before the first "
            "plan arrived (see report.md)")
    if result["messages_missing"]:
        say(f"WARNING: published but not recorded: {result['messages_missing']}")
    if plots:
        try:
            _figures_and_report(bag, numbers, out, result, namespace)
        except Exception as exc:  # a partial run's figures must not cost its summary
            if not result["partial"]:
                raise
            say(f"no figures or report for this partial run ({type(exc).__name__}: {exc})")


def _figures_and_report(bag: Path, numbers: Numbers, out: Path, result: dict[str, Any], namespace: str) -> None:
    from fxts_analysis import outputs  # noqa: PLC0415 - matplotlib is slow to import

    files, written = outputs.figures_and_report(bag, out, numbers, result, namespace=namespace)
    for f in files:
        say(f"plot:    {f}")
    say(f"report:  {written}")


def remake_report(run_dir: Path) -> int:
    """``launch.py report DIR``: the figures and ``report.md`` of the run in ``run_dir`` again,
    from its ``run.mcap``, ``params.yaml`` and ``summary.json`` (written when it has none, or only
    the error of a failed summary). Returns the exit code (2: not a run directory it can read)."""
    import sys  # noqa: PLC0415

    from fxts_analysis import scenarios, summary  # noqa: PLC0415
    from fxts_analysis.guarantee import Premises  # noqa: PLC0415
    from fxts_bag.repair import is_finalised  # noqa: PLC0415

    def refuse(text: str) -> int:
        print(f"launch.py report: {text}", file=sys.stderr)
        return 2

    if not run_dir.is_dir():
        return refuse(f"{run_dir} is not a directory (give the --out DIR of a run)")
    from fxts_analysis.figure_pool import default_workers  # noqa: PLC0415

    try:
        default_workers()
    except ValueError as exc:
        return refuse(str(exc))
    bag, params = run_dir / "run.mcap", run_dir / "params.yaml"
    for need in (bag, params):
        if not need.is_file():
            return refuse(f"{run_dir} is not a run directory: it has no {need.name}")
    if not is_finalised(bag):
        return refuse(f"{bag} is truncated or was not finalised: run `launch.py repair {run_dir}` first")
    try:
        numbers = scenarios.load(str(params)).numbers()
    except scenarios.ScenarioError as exc:
        return refuse(str(exc))
    try:
        kept = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        kept = None
    namespace = run_namespace(run_dir)
    if not isinstance(kept, dict) or "periods" not in kept:
        aborted = kept.get("aborted") if isinstance(kept, dict) else None
        kept = summary.summarize(bag, numbers, aborted=aborted or NOT_FINISHED, namespace=namespace,
                                 premises=Premises.for_run(run_dir, numbers))
        write_summary(run_dir, mark_partial(kept, numbers))
        say(f"summary: {run_dir / 'summary.json'} (written from the recording)")
    if kept.get("scenario"):  # params.yaml is named params; the run knew its scenario's name
        numbers = dataclasses.replace(numbers, name=str(kept["scenario"]))
    result = mark_partial(kept, numbers)
    say(verdict_line(result))
    _figures_and_report(bag, numbers, run_dir, result, kept.get("namespace") or namespace)
    return 0
