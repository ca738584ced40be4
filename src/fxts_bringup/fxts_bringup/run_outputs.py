"""After a run: its recording repaired if need be, summarised, judged, plotted and reported."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from fxts_analysis.scenarios import Numbers

__all__ = ["repair_in_place", "say", "summary_after_repair", "write_outputs", "write_summary"]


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
    result = summary.summarize(bag, numbers, aborted="the run did not finish; summary written from the recording "
                               "by launch.py repair", namespace=run_namespace(run_dir),
                               premises=Premises.for_run(run_dir, numbers))
    write_summary(run_dir, result)
    print(f"[repair] summary: {summary_path}")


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
    write_summary(out, result)
    say(f"bag:     {bag}")
    say(f"summary: {out / 'summary.json'}")
    say(f"verdict: {report.verdict_text(result['periodic_safety'])}; max ‖x(iT) − z_i‖/c "
        f"{report.number(result['max_dist_ratio'])}, max |u| {report.number(result['max_abs_u'])} V, "
        f"left X: {report.yes_no(result['left_safe_set'])}, "
        f"{report.first_infeasible_text(result['first_mpc_infeasible_period'])}")
    say(f"guarantee: {report.guarantee_text(result)}")
    if result["commands_without_reference"]:
        say(f"WARNING: {result['commands_without_reference']:,} commands were sent with u = 0 before the first "
            "plan arrived (see report.md)")
    if result["messages_missing"]:
        say(f"WARNING: published but not recorded: {result['messages_missing']}")
    if plots:
        files, written = outputs.figures_and_report(bag, out, numbers, result, namespace=namespace)
        for f in files:
            say(f"plot:    {f}")
        say(f"report:  {written}")
