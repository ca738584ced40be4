"""``summary.json`` of a run, computed from the recorded MCAP alone (ROS-free; decoded with rosbags).

The verdict is the paper's periodic safety, checked on what was recorded rather than on any
node's opinion: period ``i`` covers ``[(i-1)T, iT)``; its target ``z_i`` is the ``z_target`` of
the reference with ``period = i-1``; ``x(iT)`` is the state at that boundary step; the run is
periodically safe when every completed period ends within ``c`` of its target and inside
``X_T``, the state never leaves ``X = X_T ⊕ D`` (Euclidean distance to the box ``<= d``), and
``|u| <= u_max`` throughout.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from fxts_analysis.safety import U_TOL, distance_to_box
from fxts_analysis.scenarios import Numbers
from fxts_ros.diagnostic_keys import COMPLETE, FINAL, published_counts

__all__ = ["Run", "load_run", "summarize"]

NS_PER_S = 1_000_000_000
STATE = "/segway/state"
VOLTAGE = "/segway/voltage"
REFERENCE = "/fxts/reference"
STATUS = "/fxts/controller_status"
DIAGNOSTICS = "/diagnostics"
PLANT_FRAMES = ("base_link", "")  # segway_sim's header.frame_id (copied into the controller's answers);
# empty for recordings written by other tools


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)


def constants(schema: str, prefix: str) -> dict[int, str]:
    """``{value: name}`` of the ``PREFIX_*`` constants of a ``.msg`` text (first part only)."""
    first = schema.split("=" * 80, 1)[0]
    out: dict[int, str] = {}
    for m in re.finditer(rf"^\s*\w+\s+{prefix}_(\w+)\s*=\s*(\d+)", first, flags=re.MULTILINE):
        out[int(m.group(2))] = m.group(1).lower()
    return out


@dataclass
class Run:
    """The decoded time series of a run (SI units; times in integer ns of simulation time)."""

    state_step: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    state_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    u_applied: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cmd_step: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_l: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    h: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qp_status: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ctl_mode: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ctl_solve_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    references: dict[int, dict[str, Any]] = field(default_factory=dict)
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    qp_names: dict[int, str] = field(default_factory=dict)
    mode_names: dict[int, str] = field(default_factory=dict)
    plan_names: dict[int, str] = field(default_factory=dict)
    log_span_s: float = 0.0
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)
    """The last key/values of each node's /diagnostics (by status name)."""
    final_nodes: list[str] = field(default_factory=list)
    """Nodes whose final diagnostics were recorded (a killed node has none)."""
    foreign_states: int = 0
    """States not from the plant (another frame_id, non-finite, a repeated step): not in the trajectory."""
    foreign_commands: int = 0
    foreign_references: int = 0
    """VoltageCommands not answering a plant state (another frame_id): not in the input series."""
    bad_commands: int = 0
    """The controller's VoltageCommands (frame of the plant) that are non-finite: must be 0."""


def recorded_counts(path: Path) -> tuple[dict[str, int], float]:
    """Messages per topic from the MCAP summary statistics, and the log-time span [s]."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        msg = f"{path} has no summary section with statistics (was the recording finalised?)"
        raise ValueError(msg)
    stats = summary.statistics
    counts: dict[str, int] = {}
    for cid, n in stats.channel_message_counts.items():
        topic = summary.channels[cid].topic
        counts[topic] = counts.get(topic, 0) + n
    span = (stats.message_end_time - stats.message_start_time) / NS_PER_S if stats.message_count else 0.0
    return counts, span


def _decode_mcap_ros2(cache: dict[str, Any], conn: Any, raw: bytes) -> Any:
    """Decode with mcap_ros2 instead (rosbags refuses e.g. a trailing empty float64[] that
    Fast CDR pads differently)."""
    from mcap_ros2._dynamic import generate_dynamic  # noqa: PLC0415

    decoder = cache.get(conn.msgtype)
    if decoder is None:
        schema = conn.msgdef.data if hasattr(conn.msgdef, "data") else str(conn.msgdef)
        decoder = cache[conn.msgtype] = generate_dynamic(conn.msgtype, schema)[conn.msgtype]
    return decoder(raw)


def run_topics(namespace: str = "/") -> tuple[str, str, str, str]:
    """The state, voltage, reference and controller-status topics of a run under ``namespace``."""
    ns = namespace.rstrip("/")
    return tuple(ns + t for t in (STATE, VOLTAGE, REFERENCE, STATUS))  # type: ignore[return-value]


def load_run(path: str | Path, namespace: str = "/") -> Run:
    """Decode the topics the summary and plots need (the run's nodes under ``namespace``)."""
    STATE, VOLTAGE, REFERENCE, STATUS = run_topics(namespace)  # noqa: N806 - the module's names, resolved
    path = Path(path)
    run = Run()
    run.recorded, run.log_span_s = recorded_counts(path)
    states: list[tuple[int, int, float, float, float, float, float]] = []
    cmds: list[tuple[int, float, float, float]] = []
    stats: list[tuple[int, float, int, int, float]] = []
    last_diag: dict[str, dict[str, int]] = {}
    seen_steps: set[int] = set()
    with AnyReader([path]) as reader:
        wanted = {STATE, VOLTAGE, REFERENCE, STATUS, DIAGNOSTICS}
        conns = [c for c in reader.connections if c.topic in wanted]
        for c in conns:
            schema = c.msgdef.data if hasattr(c.msgdef, "data") else str(c.msgdef)
            if c.topic == STATUS:
                run.qp_names = constants(schema, "QP")
                run.mode_names = constants(schema, "MODE")
            elif c.topic == REFERENCE:
                run.plan_names = constants(schema, "STATUS")
        fallback: dict[str, Any] = {}
        for conn, _t, raw in reader.messages(connections=conns):
            try:
                m = reader.deserialize(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - rosbags disagrees with Fast CDR on some paddings
                m = _decode_mcap_ros2(fallback, conn, raw)
            topic = conn.topic
            if topic == STATE:
                values = (m.p, m.v, m.theta, m.omega)
                step = int(m.step)
                if (m.header.frame_id not in PLANT_FRAMES or step in seen_steps
                        or not all(math.isfinite(v) for v in values)):
                    run.foreign_states += 1  # bad input from outside the graph, not the plant's
                    continue
                seen_steps.add(step)
                states.append((step, _stamp_ns(m.header), *values, getattr(m, "u_applied", math.nan)))
            elif topic == VOLTAGE:
                if m.header.frame_id not in PLANT_FRAMES:
                    run.foreign_commands += 1
                    continue
                if not math.isfinite(m.u):
                    run.bad_commands += 1
                cmds.append((int(m.step), m.u, m.u_l, m.u_m))
            elif topic == STATUS:
                stats.append((_stamp_ns(m.header), m.h, int(m.qp_status), int(getattr(m, "mode", 0)),
                              getattr(m, "solve_time_s", math.nan)))
            elif topic == REFERENCE:
                if m.header.frame_id not in PLANT_FRAMES or int(m.period) in run.references:
                    # The planner publishes one plan per period, stamped like the plant's state;
                    # anything else (a second plan for a period, another frame) is outside input.
                    run.foreign_references += 1
                    continue
                run.references[int(m.period)] = {
                    "period": int(m.period),
                    "step": int(getattr(m, "step", -1)),
                    "t_ns": _stamp_ns(m.header),
                    "z_reset": [float(v) for v in m.z_reset],
                    "z_target": [float(v) for v in m.z_target],
                    "u_m": float(m.u_m),
                    "feasible": bool(m.feasible),
                    "status": int(m.status),
                    "solve_time_s": float(getattr(m, "solve_time_s", math.nan)),
                }
            else:  # /diagnostics: each node's last message holds its final publish counts
                for st in m.status:
                    values = run.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
                    if (FINAL in values or COMPLETE in values) and st.name not in run.final_nodes:
                        run.final_nodes.append(st.name)  # counts complete: finished, or deactivated
                    counts = published_counts(values)
                    if counts:
                        last_diag[st.name] = counts
    for counts in last_diag.values():
        for topic, n in counts.items():
            run.published[topic] = run.published.get(topic, 0) + n
    if states:
        a = np.array(states, dtype=object)
        order = np.argsort(a[:, 0].astype(np.int64), kind="stable")
        a = a[order]
        run.state_step = a[:, 0].astype(np.int64)
        run.state_t_ns = a[:, 1].astype(np.int64)
        run.x = a[:, 2:6].astype(float)
        run.u_applied = a[:, 6].astype(float)
    if cmds:
        b = np.array(cmds, dtype=float)
        order = np.argsort(b[:, 0], kind="stable")
        b = b[order]
        run.cmd_step, run.u, run.u_l, run.u_m = b[:, 0].astype(np.int64), b[:, 1], b[:, 2], b[:, 3]
    if stats:
        s = np.array(stats, dtype=float)
        s = s[np.argsort(s[:, 0], kind="stable")]
        run.status_t_ns = s[:, 0].astype(np.int64)
        run.h, run.qp_status, run.ctl_mode, run.ctl_solve_s = (
            s[:, 1], s[:, 2].astype(np.int64), s[:, 3].astype(np.int64), s[:, 4])
    return run


def _pct(a: np.ndarray, q: float) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.percentile(a, q)) if a.size else None


def _counts(values: np.ndarray, names: dict[int, str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for v, n in zip(*np.unique(values, return_counts=True)):
        out[names.get(int(v), str(int(v)))] = int(n)
    return out


def _counter(run: Run, node: str, key: str) -> int | None:
    for name, values in run.diagnostics.items():
        if name.rstrip("/").rsplit("/", 1)[-1] == node and key in values:
            try:
                return int(float(values[key]))
            except ValueError:
                return None
    return None


def bad_input(run: Run) -> dict[str, Any]:
    """What the graph rejected or ignored (from the recording and the nodes' last diagnostics)."""
    qp_bad = next((v for v, n in run.qp_names.items() if n == "bad_input"), None)
    return {
        "controller_bad_input": int(np.count_nonzero(run.qp_status == qp_bad)) if qp_bad is not None else 0,
        "controller_rejected_references": _counter(run, "fxts_controller", "rejected_references"),
        "controller_ignored_states": _counter(run, "fxts_controller", "ignored_states"),
        "controller_output_guard": _counter(run, "fxts_controller", "output_guard"),
        "plant_rejected_nonfinite": _counter(run, "segway_sim", "rejected_nonfinite"),
        "plant_rejected_wrong_step": _counter(run, "segway_sim", "rejected_wrong_step"),
        "foreign_states_recorded": run.foreign_states,
        "foreign_commands_recorded": run.foreign_commands,
        "foreign_references_recorded": run.foreign_references,
        "bad_commands_published": run.bad_commands,
    }


def loop_speed(run: Run) -> tuple[float | None, float | None]:
    """``(loop_real_time_factor, exchanges_per_s)`` from the plant's final diagnostics: simulated
    time, and state -> command -> state exchanges, over the wall time from state 0 to the last
    state (the loop's own speed, without start-up and shutdown)."""
    plant = next((v for name, v in run.diagnostics.items() if name.rsplit("/", 1)[-1] == "segway_sim"), {})
    try:
        wall_s, steps = float(plant["wall_s"]), int(float(plant["steps"]))
    except (KeyError, ValueError):
        return None, None
    if not wall_s > 0 or not run.state_t_ns.size:
        return None, None
    sim_s = (int(run.state_t_ns[-1]) - int(run.state_t_ns[0])) / NS_PER_S
    return sim_s / wall_s, steps / wall_s


def summarize(
    path: str | Path, numbers: Numbers, *, wall_time_s: float | None = None, run: Run | None = None,
    aborted: str | None = None, composition: dict[str, list[str]] | None = None, namespace: str = "/",
) -> dict[str, Any]:
    """The summary of the run recorded at ``path`` (see the module docstring and docs/interfaces.md).

    ``aborted`` is the reason the run was stopped early (None: it completed); ``composition`` is
    ``{process name: node names}`` as the launcher started them; ``namespace`` the nodes'.
    """
    run = run if run is not None else load_run(path, namespace)
    period_ns = round(numbers.period_s * NS_PER_S)
    bounds = np.array(numbers.x_t_bounds, dtype=float)
    c, d, u_max = numbers.c, numbers.d, numbers.u_max
    t_ns = run.state_t_ns
    last_t_ns = int(t_ns[-1]) if t_ns.size else 0
    by_t = {int(t): j for j, t in enumerate(t_ns)}

    periods: list[dict[str, Any]] = []
    for i in range(1, last_t_ns // period_ns + 1):
        j = by_t.get(i * period_ns)
        ref = run.references.get(i - 1)
        nxt = run.references.get(i)
        entry: dict[str, Any] = {"i": i, "t": i * period_ns / NS_PER_S}
        if j is None or ref is None:
            entry.update(dist_to_target=None, x_in_XT=None if j is None else bool(
                np.all(np.abs(run.x[j]) <= bounds)), within_c=False)
        else:
            x = run.x[j]
            dist = float(np.linalg.norm(x - np.array(ref["z_target"])))
            entry.update(dist_to_target=dist, x_in_XT=bool(np.all(np.abs(x) <= bounds)),
                         within_c=dist <= c)
        entry["mpc_feasible"] = None if nxt is None else nxt["feasible"]
        entry["planner_status"] = None if nxt is None else run.plan_names.get(nxt["status"], nxt["status"])
        periods.append(entry)

    outside_xt = distance_to_box(run.x, bounds) if t_ns.size else np.zeros(0)
    left_safe = bool(np.any(outside_xt > d)) if outside_xt.size else False
    left_xt_periods = sorted({int(t // period_ns) + 1 for t in t_ns[outside_xt > 0]}) if t_ns.size else []
    u_series = run.u if run.u.size else run.u_applied[np.isfinite(run.u_applied)]
    max_abs_u = float(np.max(np.abs(u_series))) if u_series.size else None
    u_ok = max_abs_u is None or max_abs_u <= u_max * (1 + U_TOL)
    dists = [p["dist_to_target"] for p in periods if p["dist_to_target"] is not None]
    periods_ok = all(p["within_c"] and p["x_in_XT"] for p in periods)
    infeasible = sorted(i for i, r in run.references.items() if not r["feasible"])
    dt_ns = round(numbers.dt_s * NS_PER_S)
    sim_time_s = last_t_ns / NS_PER_S
    published = dict(sorted(run.published.items()))
    missing = {t: n - run.recorded.get(t, 0) for t, n in published.items() if n > run.recorded.get(t, 0)}
    # More recorded than the graph's nodes reported: publishers outside the graph, or a killed node.
    extra = {t: run.recorded.get(t, 0) - n for t, n in published.items() if n < run.recorded.get(t, 0)}
    mode_counts = _counts(run.ctl_mode, run.mode_names) if run.ctl_mode.size else {}
    plan_status = np.array([r["status"] for r in run.references.values()], dtype=np.int64)
    plan_solve = np.array([r["solve_time_s"] for r in run.references.values()], dtype=float)
    loop_rtf, exchanges = loop_speed(run)
    no_ref = next((v for v, n in run.qp_names.items() if n == "no_reference"), None)
    waited = run.qp_status == no_ref if no_ref is not None else np.zeros(0, dtype=bool)

    return json_safe({
        "scenario": numbers.name,
        "controller_mode": numbers.controller_mode,
        "mode": numbers.mode,
        "composition": composition,
        "namespace": namespace,
        "loop_real_time_factor": loop_rtf,
        "exchanges_per_s": exchanges,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s if wall_time_s is not None else run.log_span_s,
        # The plant's meaning: simulated over wall time of the loop, state 0 to the last state.
        "real_time_factor": loop_rtf,
        # The same over the whole run, start-up and shutdown included.
        "run_real_time_factor": (sim_time_s / wall_time_s) if wall_time_s else None,
        "steps": int(run.state_step[-1]) if run.state_step.size else 0,
        # No completed period is no evidence of safety (all() of nothing would say True).
        "periodic_safety": bool(periods and periods_ok and not left_safe and u_ok),
        "max_dist_ratio": (max(dists) / c) if dists else None,
        "max_abs_u": max_abs_u,
        "left_safe_set": left_safe,
        "first_mpc_infeasible_period": infeasible[0] if infeasible else None,
        "periods": periods,
        "messages_recorded": dict(sorted(run.recorded.items())),
        "messages_published": published,
        "messages_missing": missing,
        "messages_extra": extra,
        "aborted": aborted,
        "nodes_final_diagnostics": sorted(set(run.final_nodes)),
        "bad_input": bad_input(run),
        "periods_completed": len(periods),
        "left_target_set_periods": left_xt_periods,
        "max_dist_outside_XT": float(outside_xt.max()) if outside_xt.size else None,
        "time_outside_XT_s": float(np.count_nonzero(outside_xt > 0) * dt_ns / NS_PER_S),
        "input_bound_met": u_ok,
        # Commands sent with u = 0 because no plan had arrived yet (status no_reference).
        "commands_without_reference": int(np.count_nonzero(waited)),
        "without_reference_until_s": float(run.status_t_ns[waited].max() / NS_PER_S) if waited.any() else None,
        "controller_status_counts": _counts(run.qp_status, run.qp_names) if run.qp_status.size else {},
        "controller_mode_counts": mode_counts,
        "planner_status_counts": _counts(plan_status, run.plan_names) if plan_status.size else {},
        "infeasible_mpc_periods": infeasible,
        "controller_solve_time_s": {"p50": _pct(run.ctl_solve_s, 50), "p99": _pct(run.ctl_solve_s, 99),
                                    "max": _pct(run.ctl_solve_s, 100)},
        "planner_solve_time_s": {"p50": _pct(plan_solve, 50), "max": _pct(plan_solve, 100)},
        "final_state": run.x[-1].tolist() if t_ns.size else None,
        "parameters": {"period_s": numbers.period_s, "dt_s": numbers.dt_s, "c": c, "d": d,
                       "x_t_bounds": list(numbers.x_t_bounds), "u_max": u_max, "um_max": numbers.um_max},
    })


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
