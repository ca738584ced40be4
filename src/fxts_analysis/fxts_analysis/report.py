"""A run's ``report.md``, and the wording of values for people (no ``None``, ``False`` or dicts).

The verdict comes first, then the mode and speed of the run, what to be wary of (commands sent
before the first plan arrived), the key numbers, the periods and the figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["counts_text", "first_infeasible_text", "guarantee_section", "guarantee_text", "mode_text", "number",
           "partial_text", "verdict_text", "write_report", "yes_no"]


def yes_no(value: bool | None) -> str:
    return "n/a" if value is None else ("yes" if value else "no")


def number(value: float | None, digits: int = 4) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def counts_text(counts: dict[str, int]) -> str:
    """``{'solved': 4001, 'relaxed': 3}`` as ``solved 4,001, relaxed 3`` (``none`` when empty)."""
    return ", ".join(f"{name.replace('_', ' ')} {n:,}" for name, n in counts.items()) or "none"


def first_infeasible_text(period: int | None) -> str:
    return "MPC feasible at every period" if period is None else f"MPC first infeasible at {period}T"


def verdict_text(safe: bool | None, *, partial: bool = True) -> str:
    """The verdict in words; None is none: a run that stopped early (``summary.json`` ``partial``)
    or, ``partial`` False, one that completed no period (shorter than one period T)."""
    if safe is None:
        return "no verdict (partial run)" if partial else "no verdict (no completed period)"
    return "periodically safe" if safe else "NOT periodically safe"


def summary_verdict_text(summary: dict[str, Any]) -> str:
    """:func:`verdict_text` of a ``summary.json``: its ``periodic_safety``, and why it is none."""
    return verdict_text(summary["periodic_safety"], partial=bool(summary.get("partial")))


def partial_text(summary: dict[str, Any]) -> str | None:
    """``interrupted at t = 1.234 s of 5 s simulated (6 of 25 periods)`` for a run that stopped
    early, None for a complete one."""
    if not summary.get("partial"):
        return None
    why = summary.get("aborted") or "stopped early"
    at = summary.get("stopped_at_s")
    at_text = "" if at is None else f" at t = {at:.4g} s"
    of = summary.get("duration_s")
    params = summary.get("parameters") or {}
    period = params.get("period_s")
    planned = f" of {round(of / period)}" if of and period else ""
    of_text = "" if not of else f" of {of:g} s simulated"
    head = f"interrupted{at_text}{of_text}" if why == "interrupted" else f"stopped{at_text}{of_text} ({why})"
    return f"{head}; {summary.get('periods_completed', 0)}{planned} periods completed"


def _partial_lines(summary: dict[str, Any]) -> list[str]:
    text = partial_text(summary)
    if text is None:
        return []
    so_far = summary.get("periodic_safety_so_far")
    judged = ("every completed period ended within c of its target, in X_T, with x in X and |u| <= u_max"
              if so_far else "not every completed period was safe")
    return [f"> **Partial run: {text}.** There is no verdict on a run that did not finish; so far, {judged}.", ""]


def guarantee_text(summary: dict[str, Any]) -> str:
    """``3 guaranteed, 12 observed, 10 violated of 25 periods`` (the fixed-time guarantee's classes)."""
    counts = (summary.get("guarantee") or {}).get("periods") or {}
    total = sum(counts.values())
    if not total:
        return "no completed period"
    return ", ".join(f"{counts.get(name, 0)} {name}" for name in ("guaranteed", "observed", "violated")) + \
        f" of {total} periods"


PREMISE_TEXT = {
    "fxt_mode": "the controller ran the fixed-time condition",
    "plan_feasible": "the plan that set the target was feasible",
    "status_recorded": "a controller status for every step",
    "settling_time": "the settling-time bound from the period's start within T",
    "qp_solved": "the QP met the fixed-time condition (not relaxed)",
    "paper_relaxation": "the slack relaxed by the paper's δ|h| (no floor in effect)",
    "assumption3": "Assumption 3: δ/(2α) ≤ r̄ where h < 0",
    "unsaturated": "the input unsaturated",
    "sampled_data": "every premise held at the samples, yet the period ended outside C_i",
    "no_target": "no target or no boundary state",
}
"""How report.md words each premise (docs/reproduction.md has the inequalities)."""


def premise_text(name: str | None, step: int | None = None) -> str:
    if name is None:
        return "none"
    return f"{name.replace('_', ' ')}" + (f" at step {step:,}" if step is not None else "")


def guarantee_section(summary: dict[str, Any]) -> list[str]:
    """``report.md``'s section on the fixed-time guarantee: the classes, the premises, what failed."""
    g = summary.get("guarantee")
    if not g:
        return []
    p = g["premises"]
    first = g.get("first_failed_premise_counts") or {}
    lines = [
        "## The fixed-time guarantee, per period",
        "",
        f"{guarantee_text(summary)}: **guaranteed** means every premise of the fixed-time theorem held at every "
        "sample of the period and it ended within c of its target; **observed** that it ended within c although "
        "a premise failed; **violated** that it did not (the premise that failed first is named).",
        "",
        f"- checked against: mode {p['mode']}, α = {number(p['alpha'])} /s ({p['alpha_rule']} rule), μ = {p['mu']:g}, "
        f"k = {p['k']:g}, r = {p['r']:g}, r̄ = {number(p['r_bar'])} (Assumption 3), slack floor "
        f"{number(p['slack_floor'])}, u_max = {p['u_max']:g} V, T = {p['period_s']:g} s; the paper's worst-case "
        f"settling bound {number(p['definition3_bound_s'])} s",
        "- premises: " + "; ".join(PREMISE_TEXT[n] for n in g["checked"]),
        "- first failed premise, periods: " + (", ".join(f"{premise_text(n)} {c:,}" for n, c in
                                                          sorted(first.items(), key=lambda kv: -kv[1])) or "none"),
        "- guaranteed periods: " + (", ".join(map(str, g["guaranteed_periods"])) or "none"),
        "",
    ]
    return lines


def wall_clock_text(wc: dict[str, Any]) -> str:
    """How a realtime run kept the wall clock: its missed steps and commands, and its lag."""
    lag = (f"{1e3 * (wc.get('lag_at_end_s') or 0.0):.2f} ms behind the wall clock at the end, "
           f"{1e3 * (wc.get('max_lag_s') or 0.0):.2f} ms at worst")
    return (f"{wc.get('missed_steps') or 0:,} steps taken after their period and {wc.get('missed_commands') or 0:,} "
            f"without their command; {lag}")


def mode_text(mode: str | None, wall_clock: dict[str, Any] | None = None) -> str:
    """The mode in words; in realtime whether the plant kept the wall clock, as it reported."""
    if mode == "realtime":
        wc = wall_clock or {}
        if wc.get("kept_wall_clock") is None:
            return "realtime (the plant paces itself by the wall clock)"
        if wc["kept_wall_clock"]:
            return f"realtime: the plant kept the wall clock ({wall_clock_text(wc)})"
        return f"realtime, **not kept**: the plant fell behind the wall clock ({wall_clock_text(wc)})"
    return {"lockstep": "lockstep (the plant waits for each command: deterministic, simulated time)"}.get(
        mode or "", mode or "unknown")


def _without_reference(summary: dict[str, Any]) -> list[str]:
    n = summary.get("commands_without_reference") or 0
    if not n:
        return []
    total = sum((summary.get("controller_status_counts") or {}).values()) or n
    until = summary.get("without_reference_until_s")
    when = "" if until is None else f", up to t = {until:.4g} s"
    return [f"> **Warning:** {n:,} of {total:,} commands ({n / total:.0%}) were sent with u = 0 because no plan "
            f"had arrived yet (controller status `no_reference`{when}): the run shows the plant left to "
            "itself there, not the method.", ""]


def write_report(out: Path, summary: dict[str, Any], files: list[Path]) -> Path:
    """``report.md`` with the verdict at the top, the key numbers, the periods and the figures."""
    ratio = summary["max_dist_ratio"]
    params = summary["parameters"]
    u = summary["max_abs_u"]
    lines = [
        f"# Run report: {summary['scenario']} ({summary['controller_mode']}, {summary.get('mode') or 'unknown mode'})"
        + (", partial" if summary.get("partial") else ""),
        "",
        *_partial_lines(summary),
        f"**Verdict: {summary_verdict_text(summary)}** — {'so far: ' if summary.get('partial') else ''}max ‖x(iT) − z_i‖ / c = {number(ratio, 3)}, "
        f"max |u| = {number(u)} V (bound {params['u_max']:g} V), left the safe set X: "
        f"{yes_no(summary['left_safe_set'])}, {first_infeasible_text(summary['first_mpc_infeasible_period'])}.",
        "",
        *_without_reference(summary),
        f"- mode: {mode_text(summary.get('mode'), summary.get('wall_clock'))}",
        f"- simulated {summary['sim_time_s']:.4f} s ({summary['steps']:,} steps of {params['dt_s']:g} s); "
        f"periods completed: {summary['periods_completed']}",
        f"- real-time factor of the loop: {number(summary.get('real_time_factor'), 3)}; of the whole run "
        f"({summary['wall_time_s']:.1f} s of wall time, start-up and shutdown included): "
        f"{number(summary.get('run_real_time_factor'), 3)}",
        f"- periods where x(t) left X_T: {', '.join(map(str, summary['left_target_set_periods'])) or 'none'}",
        f"- controller statuses: {counts_text(summary['controller_status_counts'])}",
        f"- planner statuses: {counts_text(summary['planner_status_counts'])}",
        f"- messages recorded: {sum(summary['messages_recorded'].values()):,}; published but not recorded: "
        f"{counts_text(summary['messages_missing'])}",
        "",
        *guarantee_section(summary),
        "| i | t [s] | ‖x(iT) − z_i‖ | / c | x(iT) ∈ X_T | MPC feasible at iT | guarantee | premise failed first |",
        "|---|---|---|---|---|---|---|---|",
    ]
    c = params["c"]
    for p in summary["periods"]:
        dist = p["dist_to_target"]
        lines.append(f"| {p['i']} | {p['t']:.3g} | {number(dist, 3)} | "
                     f"{'n/a' if dist is None else f'{dist / c:.3g}'} | {yes_no(p['x_in_XT'])} | "
                     f"{yes_no(p['mpc_feasible'])} | {p.get('guarantee') or 'n/a'} | "
                     f"{premise_text(p.get('failed_premise'), p.get('failed_step'))} |")
    lines.append("")
    for f in files:
        lines += [f"![{f.stem}]({f.name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
