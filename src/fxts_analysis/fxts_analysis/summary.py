"""``summary.json`` of a run, from the per-period records of :mod:`fxts_analysis.period_stats`.

The verdict is the paper's periodic safety, checked on what the run did rather than on any node's
opinion: period ``i`` covers ``[(i-1)T, iT)``; its target ``z_i`` is the ``z_target`` of the plan
with ``period = i-1``; ``x(iT)`` is the state at that boundary step; the run is periodically safe
when every completed period ends within ``c`` of its target and inside ``X_T``, the state never
leaves ``X = X_T ⊕ D`` (Euclidean distance to the box ``<= d``), and ``|u| <= u_max`` throughout.
Each period is also classed ``guaranteed``, ``observed`` or ``violated`` against the fixed-time
theorem's premises (:mod:`fxts_analysis.guarantee`).

Two ways to the same summary: a node feeds a :class:`~fxts_analysis.period_stats.PeriodAccumulator`
while the run goes and hands its :class:`~fxts_analysis.period_stats.RunStats` to
:func:`summarize`; or :func:`summarize` runs the same accumulator over the recorded MCAP
(:func:`read_bag`, decoded in bulk by :mod:`fxts_analysis.bagread`), the recompute-from-the-bag-alone
path. The bag is fed in the order a lockstep run makes its values (by step: state ``k``, the plan
made from it, the controller's answer to it), so the verdict does not depend on the order in
which a recorder happened to receive them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

from fxts_analysis import bagread
from fxts_analysis.bagread import PLANT_FRAMES, constants
from fxts_analysis.guarantee import CLASSES, PREMISES, Premises
from fxts_analysis.period_stats import PeriodAccumulator, RunStats
from fxts_analysis.safety import U_TOL
from fxts_analysis.scenarios import Numbers
from fxts_ros.diagnostic_keys import COMPLETE, FINAL, published_counts

__all__ = ["BagFacts", "Run", "load_run", "read_bag", "summarize", "summary_from"]

NS_PER_S = 1_000_000_000
STATE = "/segway/state"
VOLTAGE = "/segway/voltage"
REFERENCE = "/fxts/reference"
STATUS = "/fxts/controller_status"
DIAGNOSTICS = "/diagnostics"


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)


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


def load_run_rosbags(path: str | Path, namespace: str = "/") -> Run:
    """Decode the topics the summary and plots need, message by message with rosbags (the reader
    before :mod:`fxts_analysis.bagread`; kept as an independent decoder the tests compare with)."""
    STATE, VOLTAGE, REFERENCE, STATUS = run_topics(namespace)  # noqa: N806 - the module's names, resolved
    path = Path(path)
    run = Run()
    run.recorded, run.log_span_s = recorded_counts(path)
    states: list[tuple[int, int, float, float, float, float, float]] = []
    cmds: list[tuple[int, float, float, float]] = []
    stats: list[tuple[int, float, int, int, float]] = []
    last_diag: dict[str, dict[str, int]] = {}
    seen_steps: set[int] = set()
    from rosbags.highlevel import AnyReader  # noqa: PLC0415 - only this slow path needs it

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




@dataclass
class BagFacts:
    """What a run's MCAP says besides the per-period numbers: counts, diagnostics, outside input."""

    recorded: dict[str, int] = field(default_factory=dict)
    log_span_s: float = 0.0
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)
    final_nodes: list[str] = field(default_factory=list)
    published: dict[str, int] = field(default_factory=dict)
    qp_names: dict[int, str] = field(default_factory=dict)
    mode_names: dict[int, str] = field(default_factory=dict)
    plan_names: dict[int, str] = field(default_factory=dict)
    foreign_states: int = 0
    """States of another ``frame_id`` (the accumulator's rejections are added in the summary)."""
    foreign_commands: int = 0
    foreign_references: int = 0
    bad_commands: int = 0
    commands: int = 0


_STATE_COLS = ("step", "t_ns", "p", "v", "theta", "omega")
_STATUS_COLS = ("step", "t_ns", "h", "slack", "u", "qp_status", "mode", "solve_time_s")


def _columns(items: list[tuple[int, Any]], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Objects decoded one by one (a schema other than the fixed layout) as the fixed path's arrays."""
    out: dict[str, np.ndarray] = {"key": np.array([k for k, _m in items], dtype=np.int64)}
    msgs = [m for _k, m in items]
    for name in names:
        if name == "t_ns":
            out[name] = np.array([_stamp_ns(m.header) for m in msgs], dtype=np.int64)
        else:
            out[name] = np.array([float(getattr(m, name, math.nan)) for m in msgs], dtype=np.float64)
    out["plant"] = np.array([m.header.frame_id in PLANT_FRAMES for m in msgs], dtype=bool)
    return out


def _merge(fixed: dict[str, np.ndarray] | None, items: list[tuple[int, Any]], names: tuple[str, ...]) -> dict[str, np.ndarray] | None:
    parts = [p for p in (fixed, _columns(items, names) if items else None) if p is not None]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    merged = {k: np.concatenate([p[k] for p in parts]) for k in (*names, "key", "plant")}
    order = np.argsort(merged["key"], kind="stable")
    return {k: v[order] for k, v in merged.items()}


class _ByStep:
    """Feeds an accumulator from a bag in the order a lockstep run makes its values: by step, the
    state of step k before the plan made from it before the controller's answer to it (keys
    ``3k``, ``3k + 1``, ``3k + 2``). Values are held back until the states are a period past them,
    so that one recorded a little out of order (another process's message) still finds its place."""

    def __init__(self, acc: PeriodAccumulator, n: int) -> None:
        self.acc, self.n = acc, n
        self.states: list[dict[str, np.ndarray]] = []
        self.statuses: list[dict[str, np.ndarray]] = []
        self.refs: list[tuple[int, dict[str, Any]]] = []
        self.last_state = -1

    def add(self, states: dict[str, np.ndarray] | None, statuses: dict[str, np.ndarray] | None,
            refs: list[tuple[int, dict[str, Any]]]) -> None:
        if states is not None and states["step"].size:
            self.states.append(states)
            self.last_state = max(self.last_state, int(states["step"].max()))
        if statuses is not None and statuses["step"].size:
            self.statuses.append(statuses)
        self.refs.extend(refs)
        self.feed(self.last_state - self.n)

    def feed(self, cut: int | None) -> None:
        states = _cat(self.states, _STATE_COLS)
        statuses = _cat(self.statuses, _STATUS_COLS)
        take_s = states["step"] <= cut if cut is not None else np.ones(states["step"].size, bool)
        take_t = statuses["step"] <= cut if cut is not None else np.ones(statuses["step"].size, bool)
        self.states = [{k: v[~take_s] for k, v in states.items()}] if (~take_s).any() else []
        self.statuses = [{k: v[~take_t] for k, v in statuses.items()}] if (~take_t).any() else []
        refs = [(s, r) for s, r in self.refs if cut is None or s <= cut]
        self.refs = [(s, r) for s, r in self.refs if not (cut is None or s <= cut)]
        s = {k: v[take_s] for k, v in states.items()}
        t = {k: v[take_t] for k, v in statuses.items()}
        so = np.argsort(s["step"], kind="stable")
        to = np.argsort(t["step"], kind="stable")
        refs.sort(key=lambda sr: sr[0])
        self.acc.feed_arrays(
            states=tuple(s[k][so] for k in _STATE_COLS), state_order=3 * s["step"][so].astype(np.int64),
            statuses=tuple(t[k][to] for k in _STATUS_COLS), status_order=3 * t["step"][to].astype(np.int64) + 2,
            references=[r for _s, r in refs], reference_order=[3 * st + 1 for st, _r in refs])


def _cat(parts: list[dict[str, np.ndarray]], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not parts:
        return {k: np.zeros(0, dtype=np.int64 if k in ("step", "t_ns") else np.float64) for k in names}
    return {k: np.concatenate([p[k] for p in parts]) for k in names}


def _diagnostics(facts: BagFacts, msgs: list[tuple[int, Any]], last: dict[str, dict[str, int]]) -> None:
    for _k, m in msgs:
        for st in m.status:
            values = facts.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
            if (FINAL in values or COMPLETE in values) and st.name not in facts.final_nodes:
                facts.final_nodes.append(st.name)  # counts complete: finished, or deactivated
            counts = published_counts(values)
            if counts:
                last[st.name] = counts


class _Diagnostics:
    """Every node's /diagnostics as :func:`_diagnostics` reads them, parsing only the messages that
    can change its result: each node's last one, its last one with published counts, and any with
    ``final``/``complete`` or more than one status (a node sends about one a second, all run long)."""

    MARKERS = tuple(len(w.encode()).__add__(1).to_bytes(4, "little") + w.encode() + b"\x00" for w in (FINAL, COMPLETE))
    PUBLISHED = b"published:"

    def __init__(self, parse: Callable[[bytes], Any]) -> None:
        self.parse = parse
        self.kept: dict[int, Any] = {}  # key -> parsed message
        self.last: dict[str, tuple[int, bytes]] = {}
        self.last_pub: dict[str, tuple[int, bytes]] = {}
        self.order: list[str] = []

    def add(self, items: list[tuple[int, bytes]]) -> None:
        from fxts_analysis.cdr_plain import first_status_name  # noqa: PLC0415

        for key, raw in items:
            try:
                count, name = first_status_name(raw)
            except (ValueError, IndexError, UnicodeDecodeError, Exception):  # noqa: BLE001 - a parse failure: parse it all
                count, name = -1, ""
            if count != 1 or any(m in raw for m in self.MARKERS):
                msg = self.kept[key] = self.parse(raw)
                for st in msg.status:
                    if st.name not in self.order:
                        self.order.append(st.name)
                continue
            if name not in self.last:
                self.order.append(name)
            self.last[name] = (key, raw)
            if self.PUBLISHED in raw:
                self.last_pub[name] = (key, raw)

    def into(self, facts: BagFacts, last_counts: dict[str, dict[str, int]]) -> None:
        for key, raw in (*self.last.values(), *self.last_pub.values()):
            if key not in self.kept:
                self.kept[key] = self.parse(raw)
        _diagnostics(facts, sorted(self.kept.items(), key=lambda kv: kv[0]), last_counts)
        rank = {name: k for k, name in enumerate(self.order)}
        facts.diagnostics = dict(sorted(facts.diagnostics.items(), key=lambda kv: rank.get(kv[0], len(rank))))


def _diagnostics_parser(index: bagread.BagIndex, topic: str) -> Callable[[bytes], Any]:
    """The parser of the bag's /diagnostics (its plain parser, else the generic decoder)."""
    from fxts_analysis.cdr_plain import parser_for  # noqa: PLC0415

    ch = next((c for c in index.channels.values() if c.topic == topic), None)
    if ch is None:
        return lambda raw: None
    plain = parser_for(ch.type_name, ch.schema)
    generic = bagread._generic_decoder(ch)  # noqa: SLF001

    def parse(raw: bytes) -> Any:
        if plain is not None:
            try:
                return plain(raw, 0)
            except Exception:  # noqa: BLE001 - fall back to the generic decoder
                pass
        return generic(raw)

    return parse


def read_bag(path: str | Path, numbers: Numbers, *, premises: Premises | None = None, namespace: str = "/",
             stats: bool = True, progress: Callable[[int, int], None] | None = None,
             run: Run | None = None) -> tuple[RunStats | None, BagFacts]:
    """The per-period records (``stats``: run the accumulator over the bag) and the other facts of
    the MCAP at ``path``. ``progress(chunks done, chunks)`` as it goes; ``run``, when given, is
    filled with the decoded series too (what :func:`load_run` returns)."""
    state_t, voltage_t, reference_t, status_t = run_topics(namespace)
    index = bagread.open_index(path)
    facts = BagFacts(recorded=dict(index.recorded), log_span_s=index.log_span_s)
    for ch in index.channels.values():
        if ch.topic == status_t:
            facts.qp_names, facts.mode_names = constants(ch.schema, "QP"), constants(ch.schema, "MODE")
        elif ch.topic == reference_t:
            facts.plan_names = constants(ch.schema, "STATUS")
    acc = PeriodAccumulator(numbers, premises) if stats else None
    feeder = _ByStep(acc, acc._n) if acc is not None else None  # noqa: SLF001 - its own n
    topics = [state_t, voltage_t, reference_t, DIAGNOSTICS]  # the states for their frames (outside input)
    if stats or run is not None:
        topics.append(status_t)
    last_diag: dict[str, dict[str, int]] = {}
    series: dict[str, list[dict[str, np.ndarray]]] = {"state": [], "cmd": [], "status": []}
    diags = _Diagnostics(_diagnostics_parser(index, DIAGNOSTICS))
    full = run is not None  # the series for a Run too, else only what the summary needs
    fields = {state_t: ("step", "p", "v", "theta", "omega", *(("u_applied",) if full else ())),
              voltage_t: ("step", "u", *(("u_l", "u_m") if full else ())),
              status_t: ("step", "h", "slack", "u", "qp_status", "mode", "solve_time_s")}
    for batch in bagread.iter_batches(index, topics, progress=progress, raw_topics=[DIAGNOSTICS], fields=fields):
        st = _merge(batch.fixed.get(state_t), batch.decoded.get(state_t, []), fields[state_t] + ("t_ns",))
        if st is not None:
            facts.foreign_states += int(np.count_nonzero(~st["plant"]))
            st = {k: v[st["plant"]] for k, v in st.items()}
        cmd = _merge(batch.fixed.get(voltage_t), batch.decoded.get(voltage_t, []), fields[voltage_t] + ("t_ns",))
        if cmd is not None:
            foreign = ~cmd["plant"]
            facts.foreign_commands += int(np.count_nonzero(foreign))
            cmd = {k: v[~foreign] for k, v in cmd.items()}
            facts.commands += int(cmd["step"].size)
            facts.bad_commands += int(np.count_nonzero(~np.isfinite(cmd["u"])))
        ss = _merge(batch.fixed.get(status_t), batch.decoded.get(status_t, []), _STATUS_COLS)
        refs = []
        for _k, m in batch.decoded.get(reference_t, []):
            if m.header.frame_id not in PLANT_FRAMES:
                facts.foreign_references += 1
                continue
            period = int(m.period)
            step = int(getattr(m, "step", -1))
            refs.append((step if step >= 0 else period * (acc._n if acc else 1), {  # noqa: SLF001
                "period": period, "t_ns": _stamp_ns(m.header),
                "z_reset": [float(v) for v in m.z_reset], "z_target": [float(v) for v in m.z_target],
                "u_m": float(m.u_m), "feasible": bool(m.feasible), "status": int(m.status),
                "solve_time_s": float(getattr(m, "solve_time_s", math.nan))}))
        diags.add(batch.raw.get(DIAGNOSTICS, []))
        if feeder is not None:
            feeder.add(st, ss, refs)
        if run is not None:
            for name, part in (("state", st), ("cmd", cmd), ("status", ss)):
                if part is not None:
                    series[name].append(part)
            for _s, r in refs:
                if r["period"] in run.references:
                    run.foreign_references += 1
                else:
                    run.references[r["period"]] = {**r, "step": _s}
    diags.into(facts, last_diag)
    for counts in last_diag.values():
        for topic, n in counts.items():
            facts.published[topic] = facts.published.get(topic, 0) + n
    result = None
    if feeder is not None and acc is not None:
        feeder.feed(None)
        result = acc.finish()
    if run is not None:
        _fill_run(run, facts, series)
    return result, facts


def _fill_run(run: Run, facts: BagFacts, series: dict[str, list[dict[str, np.ndarray]]]) -> None:
    run.recorded, run.log_span_s = facts.recorded, facts.log_span_s
    run.diagnostics, run.final_nodes, run.published = facts.diagnostics, facts.final_nodes, facts.published
    run.qp_names, run.mode_names, run.plan_names = facts.qp_names, facts.mode_names, facts.plan_names
    run.foreign_commands, run.bad_commands = facts.foreign_commands, facts.bad_commands
    run.foreign_references += facts.foreign_references
    if series["state"]:
        s = {k: np.concatenate([p[k] for p in series["state"]]) for k in series["state"][0]}
        q = s["p"] + s["v"] + s["theta"] + s["omega"]
        finite = (q - q) == 0.0
        order = np.argsort(s["step"], kind="stable")
        order = order[finite[order]]
        steps = s["step"][order].astype(np.int64)
        _u, first = np.unique(steps, return_index=True)  # the first recorded of a repeated step
        keep = order[first]
        run.foreign_states = facts.foreign_states + int(s["step"].size - keep.size)
        run.state_step, run.state_t_ns = s["step"][keep].astype(np.int64), s["t_ns"][keep]
        run.x = np.column_stack([s[k][keep] for k in ("p", "v", "theta", "omega")])
        run.u_applied = s["u_applied"][keep]
    else:
        run.foreign_states = facts.foreign_states
    if series["cmd"]:
        c = {k: np.concatenate([p[k] for p in series["cmd"]]) for k in series["cmd"][0]}
        order = np.argsort(c["step"], kind="stable")
        run.cmd_step = c["step"][order].astype(np.int64)
        run.u, run.u_l, run.u_m = c["u"][order], c["u_l"][order], c["u_m"][order]
    if series["status"]:
        t = {k: np.concatenate([p[k] for p in series["status"]]) for k in series["status"][0]}
        order = np.argsort(t["t_ns"], kind="stable")
        run.status_t_ns = t["t_ns"][order]
        run.h, run.qp_status = t["h"][order], t["qp_status"][order].astype(np.int64)
        run.ctl_mode, run.ctl_solve_s = t["mode"][order].astype(np.int64), t["solve_time_s"][order]


def load_run(path: str | Path, namespace: str = "/") -> Run:
    """Decode the topics the plots and tests need (the run's nodes under ``namespace``): the fast
    reader, or rosbags message by message for a file without a chunk index."""
    run = Run()
    try:
        read_bag(path, Numbers("", "fxt", 1.0, 1.0, 1.0, 2.0, (1.0,) * 4, 1.0, 1.0, 0.0), stats=False,
                 namespace=namespace, run=run)
    except ValueError:
        return load_run_rosbags(path, namespace)
    return run


def _counts(counts: dict[int, int], names: dict[int, str]) -> dict[str, int]:
    return {names.get(int(v), str(int(v))): int(n) for v, n in sorted(counts.items())}


def _counter(facts: BagFacts, node: str, key: str) -> int | None:
    for name, values in facts.diagnostics.items():
        if name.rstrip("/").rsplit("/", 1)[-1] == node and key in values:
            try:
                return int(float(values[key]))
            except ValueError:
                return None
    return None


def bad_input(stats: RunStats, facts: BagFacts) -> dict[str, Any]:
    """What the graph rejected or ignored (from the recording and the nodes' last diagnostics)."""
    qp_bad = next((v for v, n in facts.qp_names.items() if n == "bad_input"), 4)
    return {
        "controller_bad_input": int(stats.status_counts.get(qp_bad, 0)),
        "controller_rejected_references": _counter(facts, "fxts_controller", "rejected_references"),
        "controller_ignored_states": _counter(facts, "fxts_controller", "ignored_states"),
        "controller_output_guard": _counter(facts, "fxts_controller", "output_guard"),
        "plant_rejected_nonfinite": _counter(facts, "segway_sim", "rejected_nonfinite"),
        "plant_rejected_wrong_step": _counter(facts, "segway_sim", "rejected_wrong_step"),
        "foreign_states_recorded": facts.foreign_states + stats.rejected_states,
        "foreign_commands_recorded": facts.foreign_commands,
        "foreign_references_recorded": facts.foreign_references + stats.rejected_references,
        "bad_commands_published": facts.bad_commands,
    }


def loop_speed(facts: BagFacts, stats: RunStats) -> tuple[float | None, float | None]:
    """``(loop_real_time_factor, exchanges_per_s)`` from the plant's final diagnostics: simulated
    time, and state -> command -> state exchanges, over the wall time from state 0 to the last
    state (the loop's own speed, without start-up and shutdown)."""
    plant = next((v for name, v in facts.diagnostics.items() if name.rsplit("/", 1)[-1] == "segway_sim"), {})
    try:
        wall_s, steps = float(plant["wall_s"]), int(float(plant["steps"]))
    except (KeyError, ValueError):
        return None, None
    if not wall_s > 0 or stats.last_t_ns is None or stats.first_t_ns is None:
        return None, None
    sim_s = (stats.last_t_ns - stats.first_t_ns) / NS_PER_S
    return sim_s / wall_s, steps / wall_s


def wall_clock(facts: BagFacts, mode: str | None) -> dict[str, Any] | None:
    """``summary.json``'s ``wall_clock`` (realtime runs): how far the plant's simulated time was
    behind the wall clock at its last step and at worst, the steps taken after their period had
    ended and the steps that went ahead without the command answering the state before them, and
    whether the run kept the wall clock (no step missed its period). None in lockstep."""
    if mode != "realtime":
        return None
    plant = next((v for name, v in facts.diagnostics.items() if name.rsplit("/", 1)[-1] == "segway_sim"), {})

    def number(key: str) -> float | None:
        try:
            return float(plant[key])
        except (KeyError, ValueError):
            return None

    missed_steps, missed_commands = number("missed_steps"), number("missed_commands")
    out = {"lag_at_end_s": number("lag_s"), "max_lag_s": number("max_lag_s"),
           "missed_steps": None if missed_steps is None else int(missed_steps),
           "missed_commands": None if missed_commands is None else int(missed_commands)}
    out["kept_wall_clock"] = None if missed_steps is None else missed_steps == 0
    return out


def reposition_steps(facts: BagFacts) -> list[int]:
    """The steps whose state segway_sim's reset or reposition service set, from its final diagnostics."""
    plant = next((v for name, v in facts.diagnostics.items() if name.rsplit("/", 1)[-1] == "segway_sim"), {})
    return [int(k) for k in str(plant.get("reposition_steps", "")).split()]


def guarantee_summary(stats: RunStats) -> dict[str, Any]:
    """``summary.json``'s ``guarantee``: the premises' parameters and the classes of the periods."""
    counts = {name: 0 for name in CLASSES}
    first: dict[str, int] = {}
    for r in stats.records:
        counts[r.guarantee] += 1
        if r.failed_premise is not None:
            first[r.failed_premise] = first.get(r.failed_premise, 0) + 1
    guaranteed = [r.i for r in stats.records if r.guarantee == "guaranteed"]
    return {
        "premises": stats.premises.to_json(),
        "checked": list(PREMISES),
        "periods": counts,
        "first_failed_premise_counts": dict(sorted(first.items())),
        "guaranteed_periods": guaranteed,
    }


def summarize(
    path: str | Path, numbers: Numbers, *, wall_time_s: float | None = None, aborted: str | None = None,
    composition: dict[str, list[str]] | None = None, namespace: str = "/", premises: Premises | None = None,
    stats: RunStats | None = None, progress: Callable[[int, int], None] | None = None,
    facts: BagFacts | None = None,
) -> dict[str, Any]:
    """The summary of the run recorded at ``path`` (see the module docstring and docs/interfaces.md).

    ``stats``: the records a node accumulated during the run (None: accumulate them from the bag
    now, with ``premises``, default :meth:`Premises.from_numbers`); ``facts``: the recording's
    counts, diagnostics and outside input as the recorder knows them (None: read from the bag;
    with both given the bag is not read at all); ``aborted`` is the reason the run was stopped
    early (None: it completed); ``composition`` is ``{process name: node names}`` as the launcher
    started them; ``namespace`` the nodes'.
    """
    if stats is None or facts is None:
        bag_stats, bag_facts = read_bag(path, numbers, premises=premises, namespace=namespace, stats=stats is None,
                                        progress=progress)
        stats = stats if stats is not None else bag_stats
        facts = facts if facts is not None else bag_facts
    assert stats is not None
    return summary_from(stats, facts, numbers, wall_time_s=wall_time_s, aborted=aborted, composition=composition,
                        namespace=namespace)


def summary_from(stats: RunStats, facts: BagFacts, numbers: Numbers, *, wall_time_s: float | None = None,
                 aborted: str | None = None, composition: dict[str, list[str]] | None = None,
                 namespace: str = "/") -> dict[str, Any]:
    """``summary.json`` from a run's records and the bag's other facts (no decoding here)."""
    c, u_max = numbers.c, numbers.u_max
    periods = []
    for r in stats.records:
        nxt = stats.plans.get(r.i)
        entry = r.to_json()
        entry["mpc_feasible"] = None if nxt is None else nxt.feasible
        entry["planner_status"] = None if nxt is None else facts.plan_names.get(nxt.status, nxt.status)
        periods.append(entry)
    moved = reposition_steps(facts)
    n = max(1, round(numbers.period_s / numbers.dt_s))
    for entry in periods:  # period i ends with state i n: a state moved to at step s is (i-1) n < s <= i n
        entry["repositions"] = [k for k in moved if (entry["i"] - 1) * n < k <= entry["i"] * n]
    left_safe = stats.outside_X_steps > 0
    max_abs_u = stats.max_abs_u
    u_ok = stats.nonfinite_u == 0 and (max_abs_u is None or max_abs_u <= u_max * (1 + U_TOL))
    dists = [r.dist_to_target for r in stats.records if r.dist_to_target is not None]
    periods_ok = all(r.within_c and r.x_in_XT for r in stats.records)
    infeasible = sorted(i for i, p in stats.plans.items() if not p.feasible)
    sim_time_s = stats.sim_time_s
    published = dict(sorted(facts.published.items()))
    missing = {t: n - facts.recorded.get(t, 0) for t, n in published.items() if n > facts.recorded.get(t, 0)}
    # More recorded than the graph's nodes reported: publishers outside the graph, or a killed node.
    extra = {t: facts.recorded.get(t, 0) - n for t, n in published.items() if n < facts.recorded.get(t, 0)}
    plan_status = {}
    for p in stats.plans.values():
        plan_status[p.status] = plan_status.get(p.status, 0) + 1
    plan_solve = np.array([p.solve_time_s for p in stats.plans.values()], dtype=float)
    plan_solve = plan_solve[np.isfinite(plan_solve)]
    loop_rtf, exchanges = loop_speed(facts, stats)
    out = json_safe({
        "scenario": numbers.name,
        "controller_mode": numbers.controller_mode,
        "mode": numbers.mode,
        "composition": composition,
        "namespace": namespace,
        "loop_real_time_factor": loop_rtf,
        "exchanges_per_s": exchanges,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s if wall_time_s is not None else facts.log_span_s,
        # The plant's meaning: simulated over wall time of the loop, state 0 to the last state.
        "real_time_factor": loop_rtf,
        # The same over the whole run, start-up and shutdown included.
        "run_real_time_factor": (sim_time_s / wall_time_s) if wall_time_s else None,
        "wall_clock": wall_clock(facts, numbers.mode),
        "steps": stats.last_step if stats.last_step is not None else 0,
        # No completed period is no evidence either way: no verdict (null), as for a partial run.
        "periodic_safety": bool(periods_ok and not left_safe and u_ok) if stats.records else None,
        "max_dist_ratio": (max(dists) / c) if dists else None,
        "max_abs_u": max_abs_u,
        "left_safe_set": left_safe,
        "first_mpc_infeasible_period": infeasible[0] if infeasible else None,
        "periods": None,  # below: the records are JSON already
        "guarantee": guarantee_summary(stats),
        "messages_recorded": dict(sorted(facts.recorded.items())),
        "messages_published": published,
        "messages_missing": missing,
        "messages_extra": extra,
        "aborted": aborted,
        "nodes_final_diagnostics": sorted(set(facts.final_nodes)),
        "bad_input": bad_input(stats, facts),
        "periods_completed": len(stats.records),
        "left_target_set_periods": list(stats.left_XT_periods),
        "max_dist_outside_XT": stats.max_dist_outside_XT,
        "time_outside_XT_s": float(stats.outside_XT_steps * stats.dt_ns / NS_PER_S),
        "time_outside_X_s": float(stats.outside_X_steps * stats.dt_ns / NS_PER_S),
        "input_bound_met": u_ok,
        "saturated_steps": stats.saturated_steps,
        "slack_active_share": stats.slack_active_steps / stats.statuses if stats.statuses else None,
        # Commands sent with u = 0 because no plan had arrived yet (status no_reference).
        "commands_without_reference": stats.no_reference_steps,
        "without_reference_until_s": (None if stats.no_reference_until_ns is None
                                      else float(stats.no_reference_until_ns / NS_PER_S)),
        "controller_status_counts": _counts(stats.status_counts, facts.qp_names),
        "controller_mode_counts": _counts(stats.mode_counts, facts.mode_names),
        "planner_status_counts": _counts(plan_status, facts.plan_names),
        "infeasible_mpc_periods": infeasible,
        "controller_solve_time_s": {"p50": stats.solve_time_percentile(50), "p99": stats.solve_time_percentile(99),
                                    "max": stats.solve_time_max_s},
        "planner_solve_time_s": {"p50": float(np.percentile(plan_solve, 50)) if plan_solve.size else None,
                                 "max": float(plan_solve.max()) if plan_solve.size else None},
        "late_statuses": stats.late_statuses,
        # The steps whose state the plant's reset or reposition service set (segway_sim's diagnostics).
        "repositions": moved,
        "final_state": list(stats.final_state) if stats.final_state is not None else None,
        "parameters": {"period_s": numbers.period_s, "dt_s": numbers.dt_s, "c": c, "d": numbers.d,
                       "x_t_bounds": list(numbers.x_t_bounds), "u_max": u_max, "um_max": numbers.um_max},
        # The plant's true values: its input delay, model coefficients and disturbance (segway_sim.realism).
        "plant": numbers.plant,
    })
    out["periods"] = periods
    return out


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
