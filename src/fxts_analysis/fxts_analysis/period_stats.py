"""Per-period numbers of a run, accumulated as the run goes (ROS-free, O(1) memory per period).

A :class:`PeriodAccumulator` is fed the run's values as they happen, from a node's callbacks at
10 kHz or from a recorded bag, and yields at each planning instant that period's
:class:`PeriodRecord`: everything ``summary.json``'s ``periods`` and the verdict need, and the
period's guarantee class (:mod:`fxts_analysis.guarantee`). :meth:`PeriodAccumulator.finish`
returns the run's totals and every record (:class:`RunStats`); :mod:`fxts_analysis.summary`
builds ``summary.json`` from them.

Input, in the order a lockstep run makes it (plain values, so a node can feed it from messages
or CDR bytes):

* :meth:`~PeriodAccumulator.on_reference`: the plan made at ``iT`` (``period = i``); its
  ``z_target`` is ``z_{i+1}``, the target of period ``i+1``.
* :meth:`~PeriodAccumulator.on_state`: the plant's state ``x_k`` (``step = k``). A state at a
  boundary ``k = i n`` (``n = T/dt``) closes period ``i`` and is returned its record.
* :meth:`~PeriodAccumulator.on_status`: the controller's answer to state ``k``; it belongs to the
  period that contains ``k dt``, i.e. ``k // n + 1`` (the answer to a boundary state ``i n`` already
  uses the plan made from it, so it belongs to period ``i+1``).

Rules (the same on every path): a state that is not finite, or whose step is not above the last
accepted one, is rejected (counted in ``rejected_states``). A second plan for a period is rejected
(``rejected_references``). A status whose period has already closed is late: it is not in its
period's record and is counted (``late_statuses``) but it is in the run's totals. A period sees
the plan of its target only when the plan came before the state that closes it. Nothing else
depends on the order in which values come, so :meth:`PeriodAccumulator.feed_arrays`, the bulk
form a recorded bag is fed with, gives the same records as the calls, bit for bit.

Per step the calls pack their values as doubles into the open period's buffer (``struct``, no
Python object kept); at a boundary numpy reduces the buffer in place (the cost is measured in
``bench/bench_period_stats.py``). A node must pass the controller's own parameters as
``premises`` (:meth:`Premises.from_settings` or :meth:`Premises.from_values` of its ROS
parameters), and the plant's ``frame_id`` filter is the caller's: only the run's own states,
plans and statuses go in (what :mod:`fxts_analysis.bagread` calls the plant's frames).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from fxts_analysis.guarantee import (
    NO_TARGET,
    PREMISES,
    QP_SOLVED,
    SAMPLED_DATA,
    U_SAT_TOL,
    Premises,
    settling_time_bound,
)

if TYPE_CHECKING:
    from fxts_analysis.scenarios import Numbers

__all__ = ["PeriodAccumulator", "PeriodRecord", "PlanInfo", "RunStats"]

NS_PER_S = 1_000_000_000
QP_NO_REFERENCE = 5
"""``ControllerStatus.QP_NO_REFERENCE``: no plan yet, u = 0 sent."""
MODE_FXT = 0
"""``ControllerStatus.MODE_FXT``."""
U_TOL = 1e-9
"""Relative tolerance of ``|u| <= u_max`` (as :data:`fxts_analysis.safety.U_TOL`)."""
RHO_TOL = 1e-9
"""Relative tolerance of Assumption 3 (a slack clipped at ``2 α r̄`` is within it)."""
SOLVE_BIN_LO = 1e-8
SOLVE_BIN_RATIO = 1.005
SOLVE_BINS = 4200
"""Solve times are counted in geometric bins (``1e-8 s · 1.005^b``, up to 12 s): percentiles to 0.5 %."""
_LOG_RATIO = math.log(SOLVE_BIN_RATIO)
_STATE_W = 4  # p, v, theta, omega
_STATUS_W = 7  # step, h, slack, u, qp_status, mode, solve_time_s


@dataclass(frozen=True)
class PlanInfo:
    """A plan as the accumulator keeps it (one per period: O(1))."""

    period: int
    """``i``: made at ``iT``."""
    t_ns: int
    z_reset: tuple[float, ...]
    z_target: tuple[float, ...]
    u_m: float
    feasible: bool
    status: int
    solve_time_s: float


@dataclass(frozen=True)
class PeriodRecord:
    """One completed period ``i``, covering ``[(i-1)T, iT)`` (field names are summary.json's)."""

    i: int
    """The period: from ``(i-1)T`` to ``iT``."""
    t: float
    """``iT`` [s]."""
    boundary_step: int
    """``i n``, the step of ``x(iT)``."""
    x_start: tuple[float, ...] | None
    """``x((i-1)T)`` (None: that state is not in the run)."""
    x_end: tuple[float, ...] | None
    """``x(iT)`` (None: that state is not in the run)."""
    z_target: tuple[float, ...] | None
    """``z_i``, the ``z_target`` of the plan made at ``(i-1)T`` (None: no such plan, or it came
    after ``x(iT)``)."""
    z_reset: tuple[float, ...] | None
    """The reset ``z_{i-1|i-1}`` of that plan."""
    u_m: float | None
    """The planner's input over the period (V)."""
    plan_feasible: bool | None
    """Whether that plan (made at ``(i-1)T``) was feasible. summary.json's ``mpc_feasible`` is the
    next plan's, made at ``iT``."""
    plan_status: int | None
    """That plan's ``status`` code (``PlannerReference.STATUS_*``)."""
    dist_to_target: float | None
    """``||x(iT) - z_i||`` (Euclidean, state units)."""
    ratio: float | None
    """``dist_to_target / c``."""
    within_c: bool
    """``dist_to_target <= c`` (False when it is unknown)."""
    x_in_XT: bool | None  # noqa: N815 - summary.json's key
    """``x(iT)`` in the box ``X_T`` (None: ``x(iT)`` not in the run)."""
    in_X: bool  # noqa: N815
    """Every state of ``[(i-1)T, iT]`` that is in the run lies within ``d`` of ``X_T``."""
    states: int
    """States of steps ``(i-1)n .. in-1`` in the run (``n`` when none is missing)."""
    statuses: int
    """Controller statuses of those steps in the record (late ones are not)."""
    time_outside_XT_s: float  # noqa: N815
    """``dt`` times the states of ``[(i-1)T, iT)`` outside ``X_T``."""
    time_outside_X_s: float  # noqa: N815
    """``dt`` times the states of ``[(i-1)T, iT)`` more than ``d`` from ``X_T`` (outside ``X``)."""
    max_dist_outside_XT: float  # noqa: N815
    """The largest distance to ``X_T`` of a state of ``[(i-1)T, iT)`` (0: always inside)."""
    max_abs_u: float | None
    """The largest ``|u|`` of the period's statuses (None: none, or a non-finite ``u``)."""
    saturated_steps: int
    """Statuses with ``|u| >= u_max (1 - 1e-9)`` (or a non-finite ``u``)."""
    slack_active_steps: int
    """Statuses with slack ``δ > 0``."""
    slack_active_share: float | None
    """``slack_active_steps / statuses``."""
    h_start: float | None
    """``h`` at the period's first status (the smallest step)."""
    h_end: float | None
    """``h`` at its last status."""
    h_min: float | None
    rho_max: float
    """``max δ/(2α)`` over the statuses with ``h < 0`` (0: none)."""
    settling_bound_s: float | None
    """``τ(V_0, min(ρ_max, r̄))`` of :func:`fxts_analysis.guarantee.settling_time_bound`: the theorem's
    settling-time bound from the period's first sample with the slack within Assumption 3
    (None: no bound, ``V_0`` is outside the comparison system's domain)."""
    qp_not_solved_steps: int
    """Statuses whose ``qp_status`` is not ``SOLVED``."""
    guarantee: str
    """``guaranteed``, ``observed`` or ``violated`` (:mod:`fxts_analysis.guarantee`)."""
    failed_premise: str | None
    """The premise that failed first (by step; ties in the order of ``guarantee.PREMISES``), or
    ``sampled_data`` (every premise held but the return condition failed), or ``no_target``."""
    failed_step: int | None
    """The step at which it failed."""
    failed_premises: dict[str, int] = field(default_factory=dict)
    """Every failed premise and the first step where it failed."""

    def to_json(self) -> dict[str, Any]:
        """The record as JSON values (tuples as lists, ``inf``/NaN as None)."""
        out = dict(self.__dict__)
        for name in _RECORD_FLOATS:
            v = out[name]
            if v is not None and not math.isfinite(v):
                out[name] = None
        for name in _RECORD_VECTORS:
            v = out[name]
            if v is not None:
                out[name] = [x if math.isfinite(x) else None for x in v]
        out["failed_premises"] = dict(self.failed_premises)
        return out


_RECORD_FLOATS = ("t", "u_m", "dist_to_target", "ratio", "time_outside_XT_s", "time_outside_X_s",
                  "max_dist_outside_XT", "max_abs_u", "slack_active_share", "h_start", "h_end", "h_min", "rho_max",
                  "settling_bound_s")
_RECORD_VECTORS = ("x_start", "x_end", "z_target", "z_reset")


@dataclass(frozen=True)
class RunStats:
    """A run's totals and every completed period (what :func:`fxts_analysis.summary` needs)."""

    records: tuple[PeriodRecord, ...]
    """Every completed period, in order."""
    plans: dict[int, PlanInfo]
    """Every plan accepted, by the period it was made at."""
    premises: Premises
    steps_per_period: int
    dt_ns: int
    states: int
    """States accepted."""
    first_step: int | None
    """The first accepted state's step (None: no state)."""
    first_t_ns: int | None
    """Its stamp [ns]."""
    last_step: int | None
    """The last accepted state's step (None: no state)."""
    last_t_ns: int | None
    """Its stamp [ns of simulated time]."""
    final_state: tuple[float, ...] | None
    statuses: int
    """Controller statuses received (late ones included)."""
    status_counts: dict[int, int]
    """``{qp_status: n}`` over every status."""
    mode_counts: dict[int, int]
    """``{mode: n}`` over every status that carried one."""
    max_abs_u: float | None
    """The largest ``|u|`` of every status (None: none, or a non-finite one)."""
    nonfinite_u: int
    saturated_steps: int
    slack_active_steps: int
    outside_XT_steps: int  # noqa: N815
    """States of the whole run outside ``X_T``."""
    outside_X_steps: int  # noqa: N815
    """States of the whole run more than ``d`` from ``X_T``."""
    max_dist_outside_XT: float | None  # noqa: N815
    left_XT_periods: tuple[int, ...]  # noqa: N815
    """Periods (``t // T + 1`` of each state) with a state outside ``X_T``, the last unfinished
    one included."""
    no_reference_steps: int
    """Statuses ``QP_NO_REFERENCE`` (u = 0 sent before the first plan)."""
    no_reference_until_ns: int | None
    """The stamp of the last of them."""
    solve_time_bins: tuple[int, ...]
    """Counts of the controller's solve times per geometric bin (:data:`SOLVE_BIN_LO`, ratio
    :data:`SOLVE_BIN_RATIO`)."""
    solve_time_max_s: float | None
    rejected_states: int
    rejected_references: int
    late_statuses: int

    @property
    def sim_time_s(self) -> float:
        return 0.0 if self.last_t_ns is None else self.last_t_ns / NS_PER_S

    def solve_time_percentile(self, q: float) -> float | None:
        """The ``q``-th percentile of the controller's solve time, to one bin (0.5 %)."""
        counts = np.asarray(self.solve_time_bins)
        total = int(counts.sum())
        if not total:
            return None
        rank = q / 100.0 * (total - 1)
        b = int(np.searchsorted(np.cumsum(counts), rank, side="right"))
        b = min(b, SOLVE_BINS - 1)
        return float(SOLVE_BIN_LO * SOLVE_BIN_RATIO ** (b + 0.5))

    def to_json(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("records", "plans", "premises")}
        out["records"] = [r.to_json() for r in self.records]
        out["plans"] = {str(k): _json(v.__dict__) for k, v in self.plans.items()}
        out["premises"] = self.premises.to_json()
        return _json(out)


def _json(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    if isinstance(value, np.generic):
        return _json(value.item())
    return value


def _rows(pieces: list[Any], flat: list[float], width: int) -> np.ndarray:
    """The rows of a period: earlier numpy pieces, then the flat list of the calls, as one
    ``(m, width)`` float64 array (the same values whichever way they came)."""
    parts = [p for p in pieces if len(p)]
    if flat:
        parts.append(np.array(flat, dtype=np.float64).reshape(-1, width))
    if not parts:
        return np.zeros((0, width))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


_STATE_ROW = struct.Struct("<4d")  # p, v, theta, omega
_STATUS_ROW = struct.Struct("<7d")  # step, h, slack, u, qp_status, mode, solve_time_s


def _unpack(buf: bytearray, nbytes: int, width: int) -> np.ndarray:
    """The rows packed in ``buf[:nbytes]``, copied out (the buffer is reused)."""
    return np.frombuffer(buf, dtype=np.float64, count=nbytes // 8).reshape(-1, width).copy()


def _box_distance(x: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    excess = np.maximum(np.abs(x) - bounds, 0.0)
    return np.sqrt(np.sum(excess * excess, axis=1))


@dataclass
class _StatusTotals:
    """Run totals of statuses (folded from each period, the tail and the late ones)."""

    n: int = 0
    counts: dict[int, int] = field(default_factory=dict)
    modes: dict[int, int] = field(default_factory=dict)
    max_abs_u: float = 0.0
    nonfinite_u: int = 0
    saturated: int = 0
    slack_active: int = 0
    no_ref: int = 0
    no_ref_until_ns: int | None = None
    bins: np.ndarray = field(default_factory=lambda: np.zeros(SOLVE_BINS, dtype=np.int64))
    solve_max: float = -math.inf


class PeriodAccumulator:
    """Per-period records of a run, fed value by value (or in bulk) as the run goes.

    Args:
        numbers: the scenario's numbers (``T``, ``dt``, ``c``, ``d``, ``X_T``, ``u_max``).
        premises: the controller's fixed-time parameters the guarantee is checked against
            (default: the controller's defaults at ``numbers``, :meth:`Premises.from_numbers`; a
            run with other controller parameters must pass its own).
        on_record: called with each record as it closes (also the ones :meth:`on_state` returns).
    """

    def __init__(self, numbers: Numbers, premises: Premises | None = None,
                 on_record: Callable[[PeriodRecord], None] | None = None) -> None:
        self.numbers = numbers
        self.premises = premises if premises is not None else Premises.from_numbers(numbers)
        self._on_record = on_record
        self._dt_ns = round(numbers.dt_s * NS_PER_S)
        self._n = round(round(numbers.period_s * NS_PER_S) / self._dt_ns)
        if self._n < 1:
            msg = f"the period ({numbers.period_s} s) must be at least one step ({numbers.dt_s} s)"
            raise ValueError(msg)
        self._bounds = np.asarray(numbers.x_t_bounds, dtype=float)
        self._c, self._d, self._u_max = float(numbers.c), float(numbers.d), float(numbers.u_max)
        self._u_sat = self._u_max * (1.0 - U_SAT_TOL)
        # The open period i, its first step (i-1) n and its boundary i n.
        self._i = 1
        self._start = 0
        self._boundary = self._n
        self._first_state: tuple[float, ...] | None = None  # x((i-1)T) of the open period
        self._spieces: list[np.ndarray] = []
        # The calls pack each value as a double into the open period's buffer (no Python objects
        # kept; numpy reads the buffer in place at the boundary).
        self._spack = _STATE_ROW.pack_into
        self._sbuf = bytearray(_STATE_ROW.size * self._n)
        self._soff = 0
        self._tpieces: list[np.ndarray] = []
        self._tpack = _STATUS_ROW.pack_into
        self._tcap = _STATUS_ROW.size * self._n
        self._tbuf = bytearray(self._tcap)
        self._toff = 0
        self._ahead: dict[int, list[Any]] = {}
        """Statuses (pieces or flat lists) of periods not yet open."""
        self._late: list[Any] = []
        self._last_step = -1
        self._run_first_step: int | None = None
        self._run_first_t: int | None = None
        self._first_step: int | None = None
        self._last_t_ns: int | None = None
        self._states = 0
        self._plans: dict[int, PlanInfo] = {}
        self._records: list[PeriodRecord] = []
        self._rejected_states = 0
        self._rejected_refs = 0
        self._late_n = 0
        self._no_ref: list[int] = []  # stamps of QP_NO_REFERENCE statuses (rare: before the first plan)
        self._st = _StatusTotals()
        self._outside_xt = 0
        self._outside_x = 0
        self._max_out = 0.0
        self._left_xt: list[int] = []
        self._finished: RunStats | None = None

    # ---------------------------------------------------------------- the calls (10 kHz) ----

    def on_reference(self, period: int, t_ns: int, z_reset: Sequence[float], z_target: Sequence[float],
                     u_m: float, feasible: bool, status: int, *, solve_time_s: float = math.nan) -> None:
        """The plan made at ``period · T`` (a second plan for the same period is rejected)."""
        period = int(period)
        if period in self._plans:
            self._rejected_refs += 1
            return
        self._plans[period] = PlanInfo(period, int(t_ns), tuple(float(v) for v in z_reset),
                                       tuple(float(v) for v in z_target), float(u_m), bool(feasible), int(status),
                                       float(solve_time_s))

    def on_state(self, step: int, t_ns: int, p: float, v: float, theta: float, omega: float) -> PeriodRecord | None:
        """The plant's state of ``step``; returns the record of the period this boundary state closes
        (None: not a boundary, or the state was rejected)."""
        q = p + v + theta + omega
        if step <= self._last_step or q - q != 0.0:  # a repeated or old step, or a non-finite value
            self._rejected_states += 1
            return None
        self._last_step = step
        self._last_t_ns = t_ns
        if step >= self._boundary:
            if self._run_first_step is None:
                self._run_first_step, self._run_first_t = step, t_ns
            record = self._cross(step, (p, v, theta, omega))
            off = self._soff
            self._spack(self._sbuf, off, p, v, theta, omega)
            self._soff = off + 32
            return record
        if self._first_step is None:  # the period's first state (and perhaps the run's)
            if self._run_first_step is None:
                self._run_first_step, self._run_first_t = step, t_ns
            self._first_step = step
            if step == self._start:
                self._first_state = (p, v, theta, omega)
        off = self._soff
        self._spack(self._sbuf, off, p, v, theta, omega)  # at most n accepted states a period: it fits
        self._soff = off + 32
        return None

    def on_status(self, step: int, t_ns: int, h: float, slack: float, u_l: float, u_m: float, u: float,
                  qp_status: int, mode: int = -1, solve_time_s: float = math.nan) -> None:
        """The controller's answer to the state of ``step`` (``u_l``, ``u_m`` are not needed here)."""
        if qp_status == 5:  # QP_NO_REFERENCE (a literal: this runs at 10 kHz)
            self._no_ref.append(t_ns)
        if self._start <= step < self._boundary:
            off = self._toff
            if off == self._tcap:  # more statuses than steps (repeats): keep what is there
                self._flush_status()
                off = 0
            self._tpack(self._tbuf, off, step, h, slack, u, qp_status, mode, solve_time_s)
            self._toff = off + 56
        elif step >= self._boundary:
            self._ahead.setdefault(step // self._n + 1, []).append((step, h, slack, u, qp_status, mode, solve_time_s))
        else:
            self._late_n += 1
            self._late.append((step, h, slack, u, qp_status, mode, solve_time_s))

    # ------------------------------------------------------------------- in bulk (a bag) ----

    def feed_arrays(self, *, states: tuple[np.ndarray, ...] | None = None,
                    statuses: tuple[np.ndarray, ...] | None = None,
                    references: Sequence[dict[str, Any]] = (), state_order: np.ndarray | None = None,
                    status_order: np.ndarray | None = None, reference_order: Sequence[int] | None = None) -> None:
        """Feed many values at once: the same records as the calls made in recorded order, bit for bit.

        ``states = (step, t_ns, p, v, theta, omega)`` and ``statuses = (step, t_ns, h, slack, u,
        qp_status, mode, solve_time_s)`` are arrays, each in recorded order; ``references`` are
        :meth:`on_reference`'s keyword arguments. ``state_order``, ``status_order`` and
        ``reference_order`` are each value's position in the recording (any increasing key shared
        by the three); left out, every status and reference counts as recorded before every state
        of the call, which is how a lockstep run records them within a period.
        """
        if states is not None and len(states[0]):
            s_step = np.asarray(states[0], dtype=np.int64)
            s_keys = (np.asarray(state_order, dtype=np.int64) if state_order is not None
                      else np.zeros(len(s_step), dtype=np.int64))
            p, v, th, om = (np.asarray(states[j], dtype=np.float64) for j in (2, 3, 4, 5))
            # Accepted as on_state accepts: finite and above every earlier accepted step.
            q = p + v + th + om
            finite = (q - q) == 0.0
            masked = np.where(finite, s_step, np.iinfo(np.int64).min)
            prev_max = np.maximum.accumulate(np.concatenate(([self._last_step], masked)))[:-1]
            ok = finite & (s_step > prev_max)
            self._rejected_states += int(np.count_nonzero(~ok))
            a_step, a_keys = s_step[ok], s_keys[ok]
            a_t = np.asarray(states[1], dtype=np.int64)[ok]
            a_x = np.column_stack((p[ok], v[ok], th[ok], om[ok]))
        else:
            a_step = a_keys = a_t = np.zeros(0, dtype=np.int64)
            a_x = np.zeros((0, _STATE_W))
        # The accepted states that cross a boundary: each closes every period up to its step.
        crossing: list[int] = []
        if a_step.size and int(a_step[-1]) >= self._boundary:
            boundaries = np.arange(self._boundary, int(a_step[-1]) + 1, self._n, dtype=np.int64)
            crossing = sorted({int(j) for j in np.searchsorted(a_step, boundaries, side="left")})
        closes_key = {}  # period -> key of the state that closes it
        for j in crossing:
            prev = int(a_step[j - 1]) if j > 0 else self._last_step
            for period in range(max(prev, 0) // self._n + 1, int(a_step[j]) // self._n + 1):
                if period >= self._i:
                    closes_key[period] = int(a_keys[j])
        if statuses is not None and len(statuses[0]):
            t_step = np.asarray(statuses[0], dtype=np.int64)
            t_keys = (np.asarray(status_order, dtype=np.int64) if status_order is not None
                      else np.full(len(t_step), np.iinfo(np.int64).min, dtype=np.int64))
            t_ns = np.asarray(statuses[1], dtype=np.int64)
            qp = np.asarray(statuses[5], dtype=np.float64)
            rows = np.column_stack((t_step.astype(np.float64), *(np.asarray(statuses[j], dtype=np.float64)
                                                                    for j in (2, 3, 4)),
                                    qp, *(np.asarray(statuses[j], dtype=np.float64) for j in (6, 7))))
            self._no_ref.extend(int(t) for t in t_ns[qp == QP_NO_REFERENCE])
            period_of = t_step // self._n + 1
            late = period_of < self._i
            if closes_key:
                first_p = min(closes_key)
                keys_of = np.full(max(closes_key) - first_p + 1, np.iinfo(np.int64).max, dtype=np.int64)
                for period, key in closes_key.items():
                    keys_of[period - first_p] = key
                rel = period_of - first_p
                inside = (rel >= 0) & (rel < keys_of.size)
                late[inside] |= t_keys[inside] > keys_of[rel[inside]]
            if late.any():
                self._late_n += int(np.count_nonzero(late))
                self._late.append(rows[late])
            keep = np.flatnonzero(~late)
            if keep.size:
                order = keep[np.argsort(period_of[keep], kind="stable")]
                sorted_p = period_of[order]
                cuts = np.flatnonzero(np.diff(sorted_p)) + 1
                for piece_idx in np.split(order, cuts):
                    period = int(period_of[piece_idx[0]])
                    piece = rows[piece_idx]
                    if period == self._i:
                        self._flush_status()
                        self._tpieces.append(piece)
                    else:
                        self._ahead.setdefault(period, []).append(piece)
        # References in recorded order: a close sees the ones recorded before its state.
        keys = list(reference_order) if reference_order is not None else [np.iinfo(np.int64).min] * len(references)
        refs = sorted(range(len(references)), key=lambda r: keys[r])
        ri = 0
        pos = 0
        for j in crossing:
            while ri < len(refs) and keys[refs[ri]] < int(a_keys[j]):
                self.on_reference(**references[refs[ri]])
                ri += 1
            self._take_states(a_step[pos:j], a_t[pos:j], a_x[pos:j])
            x = tuple(float(val) for val in a_x[j])
            step = int(a_step[j])
            if self._run_first_step is None:
                self._run_first_step, self._run_first_t = step, int(a_t[j])
            self._last_step, self._last_t_ns = step, int(a_t[j])
            self._cross(step, x)
            self._sflat_flush()
            self._spieces.append(a_x[j:j + 1])
            pos = j + 1
        for r in refs[ri:]:
            self.on_reference(**references[r])
        self._take_states(a_step[pos:], a_t[pos:], a_x[pos:])

    def _take_states(self, step: np.ndarray, t: np.ndarray, x: np.ndarray) -> None:
        """Accepted states of the open period (no boundary among them)."""
        if not step.size:
            return
        if self._run_first_step is None:
            self._run_first_step, self._run_first_t = int(step[0]), int(t[0])
        if self._first_step is None:
            self._first_step = int(step[0])
            if self._first_step == self._start:
                self._first_state = tuple(float(val) for val in x[0])
        self._sflat_flush()
        self._spieces.append(x)
        self._last_step, self._last_t_ns = int(step[-1]), int(t[-1])

    def _sflat_flush(self) -> None:
        if self._soff:
            self._spieces.append(_unpack(self._sbuf, self._soff, _STATE_W))
            self._soff = 0

    def _flush_status(self) -> None:
        if self._toff:
            self._tpieces.append(_unpack(self._tbuf, self._toff, _STATUS_W))
            self._toff = 0

    # ------------------------------------------------------------------- the boundaries ----

    def _cross(self, step: int, x: tuple[float, ...]) -> PeriodRecord | None:
        """Close every period whose boundary ``step`` reached; the state ``x`` of ``step`` is the
        closing one's ``x(iT)`` when ``step`` is that boundary. It opens the next period."""
        record = None
        while step >= self._boundary:
            end = x if step == self._boundary else None
            record = self._close(end)
            self._i += 1
            self._start = self._boundary
            self._boundary += self._n
            self._first_step = None
            self._first_state = None
            for piece in self._ahead.pop(self._i, ()):
                if isinstance(piece, np.ndarray):
                    self._flush_status()
                    self._tpieces.append(piece)
                else:
                    if self._toff == self._tcap:
                        self._flush_status()
                    self._tpack(self._tbuf, self._toff, *piece)
                    self._toff += 56
        if step == self._start:
            self._first_step, self._first_state = step, x
        else:
            self._first_step = step
        return record if step == self._start else None

    def _close(self, x_end: tuple[float, ...] | None) -> PeriodRecord:
        i = self._i
        self._sflat_flush()
        states = _rows(self._spieces, [], _STATE_W)
        self._spieces = []
        self._flush_status()
        stats = _rows(self._tpieces, [], _STATUS_W)
        self._tpieces = []
        self._states += len(states)
        record = self._record(i, states, stats, x_end)
        self._records.append(record)
        if self._on_record is not None:
            self._on_record(record)
        return record

    def _fold_states(self, states: np.ndarray, period: int) -> tuple[int, int, float]:
        """Outside-X_T and outside-X counts and the largest distance to X_T, into the totals."""
        if not states.size:
            return 0, 0, 0.0
        dist = _box_distance(states, self._bounds)
        out_xt = int(np.count_nonzero(dist > 0.0))
        out_x = int(np.count_nonzero(dist > self._d))
        top = float(dist.max())
        self._outside_xt += out_xt
        self._outside_x += out_x
        self._max_out = max(self._max_out, top)
        if out_xt:
            self._left_xt.append(period)
        return out_xt, out_x, top

    def _fold_statuses(self, rows: np.ndarray, abs_u: np.ndarray | None = None, finite_u: np.ndarray | None = None,
                       sat: np.ndarray | None = None, active: np.ndarray | None = None) -> None:
        """A piece of statuses into the run's totals (``abs_u`` .. ``active``: computed already)."""
        t = self._st
        if not rows.size:
            return
        t.n += len(rows)
        for col, into in ((4, t.counts), (5, t.modes)):
            codes = rows[:, col]
            if col == 5 and codes[0] < 0 and codes[-1] < 0 and not np.any(codes >= 0):
                continue  # no mode given
            codes = codes[codes >= 0].astype(np.int64)  # a mode of -1: not given
            if codes.size:
                counts = np.bincount(codes)
                for code in np.flatnonzero(counts):
                    into[int(code)] = into.get(int(code), 0) + int(counts[code])
        u = rows[:, 3]
        if abs_u is None:
            abs_u = np.abs(u)
            finite_u = np.isfinite(u)
            sat = ~finite_u | (abs_u >= self._u_sat)
            active = rows[:, 2] > 0.0
        bad = int(u.size - np.count_nonzero(finite_u))
        t.nonfinite_u += bad
        top = float(abs_u.max()) if not bad else (float(abs_u[finite_u].max()) if bad < u.size else -math.inf)
        t.max_abs_u = max(t.max_abs_u, top)
        t.saturated += int(np.count_nonzero(sat))
        t.slack_active += int(np.count_nonzero(active))
        solve = rows[:, 6]
        if solve[0] == solve[0] or solve[-1] == solve[-1] or np.isfinite(solve).any():
            solve = solve[np.isfinite(solve) & (solve > 0.0)]
            if solve.size:
                b = np.clip(np.floor(np.log(solve * (1.0 / SOLVE_BIN_LO)) * (1.0 / _LOG_RATIO)), 0,
                            SOLVE_BINS - 1).astype(np.int64)
                counts = np.bincount(b)
                t.bins[:counts.size] += counts
                t.solve_max = max(t.solve_max, float(solve.max()))

    def _record(self, i: int, states: np.ndarray, rows: np.ndarray, x_end: tuple[float, ...] | None) -> PeriodRecord:
        n, dt_ns = self._n, self._dt_ns
        pr = self.premises
        start_step, boundary = (i - 1) * n, i * n
        out_xt, out_x, top = self._fold_states(states, i)
        plan = self._plans.get(i - 1)
        z = plan.z_target if plan is not None else None
        in_x = out_x == 0
        if x_end is not None:
            in_x = in_x and bool(_box_distance(np.array([x_end]), self._bounds)[0] <= self._d)
        if x_end is not None and z is not None:
            dist = float(np.linalg.norm(np.array(x_end) - np.array(z)))
            within = dist <= self._c
        else:
            dist = None
            within = False
        x_in_xt = None if x_end is None else bool(np.all(np.abs(np.array(x_end)) <= self._bounds))
        # The statuses, in step order (the reductions below do not depend on it but h_start does).
        if rows.size:
            if np.any(rows[1:, 0] < rows[:-1, 0]):
                rows = rows[np.argsort(rows[:, 0], kind="stable")]
            steps = rows[:, 0]
            h, slack, u, qp, mode = rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5]
            abs_u = np.abs(u)
            finite_u = np.isfinite(u)
            max_u = float(abs_u.max()) if finite_u.all() else None
            sat = ~finite_u | (abs_u >= self._u_sat)
            active = slack > 0.0
            self._fold_statuses(rows, abs_u, finite_u, sat, active)
            outside = h < 0.0
            rho = slack / (2.0 * pr.alpha)
            rho_max = float(rho[outside].max()) if outside.any() else 0.0
            h_start, h_end = float(h[0]), float(h[-1])
            finite_h = h[np.isfinite(h)]
            h_min = float(finite_h.min()) if finite_h.size else None
            v0 = max(0.0, -h_start) if math.isfinite(h_start) else math.inf
        else:
            steps = h = slack = u = qp = mode = rho = np.zeros(0)
            max_u, sat, active, rho_max, h_start, h_end, h_min, v0 = None, np.zeros(0, bool), np.zeros(0, bool), 0.0, \
                None, None, None, math.inf
        # The theorem's bound with the slack within Assumption 3 (where it was not, that premise fails
        # on its own step, and this is the bound had it been).
        tau = settling_time_bound(v0, min(rho_max, pr.r_bar), pr.alpha, pr.mu) if math.isfinite(v0) else math.inf

        # The premises, each with the first step where it failed.
        failed: dict[str, int] = {}

        def first(name: str, mask: np.ndarray) -> None:
            if mask.any():
                failed[name] = int(steps[int(np.argmax(mask))])

        if pr.mode != "fxt":
            failed["fxt_mode"] = start_step
        else:
            first("fxt_mode", (mode >= 0) & (mode != MODE_FXT))
        if plan is None or not plan.feasible:
            failed["plan_feasible"] = start_step
        complete = (steps.size == n and steps[0] == start_step and steps[-1] == boundary - 1
                    and bool(np.all(np.diff(steps) == 1.0)))
        if not complete:
            present = np.zeros(n, dtype=bool)
            present[(steps - start_step).astype(np.int64)] = True  # steps of this period, sorted
            if not present.all():
                failed["status_recorded"] = start_step + int(np.argmin(present))
        if not tau <= pr.period_s * (1.0 + 1e-12):
            failed["settling_time"] = start_step
        first("qp_solved", qp != QP_SOLVED)
        if pr.slack_floor > 0.0:
            first("paper_relaxation", (slack > 0.0) & (np.abs(h) < pr.slack_floor))
        first("assumption3", (h < 0.0) & (rho > pr.r_bar * (1.0 + RHO_TOL)))
        first("unsaturated", sat)
        if failed:
            order = {name: k for k, name in enumerate(PREMISES)}
            name = min(failed, key=lambda nm: (failed[nm], order[nm]))
            f_premise, f_step = name, failed[name]
        else:
            f_premise, f_step = None, None
        if dist is None:
            cls = "violated"
            if f_premise is None:
                f_premise, f_step = NO_TARGET, boundary
        elif within:
            cls = "observed" if failed else "guaranteed"
        else:
            cls = "violated"
            if f_premise is None:
                f_premise, f_step = SAMPLED_DATA, boundary
        m = len(rows)
        return PeriodRecord(
            i=i, t=boundary * self._dt_ns / NS_PER_S, boundary_step=boundary,
            x_start=self._first_state, x_end=x_end, z_target=z,
            z_reset=plan.z_reset if plan is not None else None, u_m=plan.u_m if plan is not None else None,
            plan_feasible=plan.feasible if plan is not None else None,
            plan_status=plan.status if plan is not None else None,
            dist_to_target=dist, ratio=None if dist is None else dist / self._c, within_c=within,
            x_in_XT=x_in_xt, in_X=in_x, states=len(states), statuses=m,
            time_outside_XT_s=out_xt * dt_ns / NS_PER_S, time_outside_X_s=out_x * dt_ns / NS_PER_S,
            max_dist_outside_XT=top,
            max_abs_u=max_u, saturated_steps=int(np.count_nonzero(sat)),
            slack_active_steps=int(np.count_nonzero(active)), slack_active_share=(
                int(np.count_nonzero(active)) / m if m else None),
            h_start=h_start, h_end=h_end, h_min=h_min, rho_max=rho_max,
            settling_bound_s=tau if math.isfinite(tau) else None,
            qp_not_solved_steps=int(np.count_nonzero(qp != QP_SOLVED)),
            guarantee=cls, failed_premise=f_premise, failed_step=f_step, failed_premises=failed,
        )

    # ------------------------------------------------------------------------ the end ----

    def finish(self) -> RunStats:
        """The run's totals and every completed period (the open one counts in the totals only)."""
        if self._finished is not None:
            return self._finished
        self._sflat_flush()
        self._flush_status()
        tail_states = _rows(self._spieces, [], _STATE_W)
        self._fold_states(tail_states, self._i)
        self._states += len(tail_states)
        # The last accepted state is always in the open period (a boundary state opens it).
        last_x = tuple(float(val) for val in tail_states[-1]) if len(tail_states) else None
        self._fold_statuses(_rows(self._tpieces, [], _STATUS_W))
        for pieces in self._ahead.values():
            self._fold_statuses(_rows([p for p in pieces if isinstance(p, np.ndarray)],
                                      [v for p in pieces if not isinstance(p, np.ndarray) for v in p], _STATUS_W))
        late_arrays = [p for p in self._late if isinstance(p, np.ndarray)]
        late_flat = [v for p in self._late if not isinstance(p, np.ndarray) for v in p]
        self._fold_statuses(_rows(late_arrays, late_flat, _STATUS_W))
        t = self._st
        no_finite = t.nonfinite_u > 0
        self._finished = RunStats(
            records=tuple(self._records), plans=dict(sorted(self._plans.items())), premises=self.premises,
            steps_per_period=self._n, dt_ns=self._dt_ns, states=self._states,
            first_step=self._run_first_step, first_t_ns=self._run_first_t,
            last_step=None if last_x is None else self._last_step, last_t_ns=self._last_t_ns,
            final_state=last_x, statuses=t.n, status_counts=dict(sorted(t.counts.items())),
            mode_counts=dict(sorted(t.modes.items())),
            max_abs_u=None if (t.n == 0 or no_finite) else t.max_abs_u, nonfinite_u=t.nonfinite_u,
            saturated_steps=t.saturated, slack_active_steps=t.slack_active,
            outside_XT_steps=self._outside_xt, outside_X_steps=self._outside_x,
            max_dist_outside_XT=self._max_out if self._states else None,
            left_XT_periods=tuple(sorted(set(self._left_xt))), no_reference_steps=len(self._no_ref),
            no_reference_until_ns=max(self._no_ref) if self._no_ref else None,
            solve_time_bins=tuple(int(b) for b in t.bins),
            solve_time_max_s=t.solve_max if math.isfinite(t.solve_max) else None,
            rejected_states=self._rejected_states, rejected_references=self._rejected_refs,
            late_statuses=self._late_n,
        )
        return self._finished


def numbers_of_loop(settings: Any, name: str = "closed loop") -> Numbers:
    """The :class:`~fxts_analysis.scenarios.Numbers` of a :class:`~fxts_analysis.closed_loop.LoopSettings`."""
    from segway_sim.realism import describe  # noqa: PLC0415

    from fxts_analysis.scenarios import Numbers  # noqa: PLC0415

    pl = settings.planner
    return Numbers(name=name, controller_mode=settings.controller.mode, period_s=pl.period_s, dt_s=settings.plant.dt,
                   c=pl.c, d=pl.d, x_t_bounds=tuple(pl.x_t_bounds), u_max=settings.plant.u_max, um_max=pl.um_max,
                   duration_s=settings.duration_s, plant=describe(settings.plant))


def from_loop(result: Any, name: str = "closed loop") -> RunStats:
    """The records of a single-process run (:func:`fxts_analysis.closed_loop.run_closed_loop`'s
    result), through the same accumulator the graph's run goes through, checked against the run's
    own controller settings."""
    s = result.settings
    numbers = numbers_of_loop(s, name)
    acc = PeriodAccumulator(numbers, Premises.from_settings(s.controller))
    dt_ns = round(s.plant.dt * NS_PER_S)
    n_states, n_steps = len(result.x), len(result.u)
    steps = np.arange(n_states, dtype=np.int64)
    k = np.arange(n_steps, dtype=np.int64)
    n = s.steps_per_period
    refs = [{"period": p.i, "t_ns": p.i * n * dt_ns, "z_reset": tuple(float(v) for v in p.z_reset),
             "z_target": tuple(float(v) for v in p.z_target), "u_m": float(p.u_m), "feasible": bool(p.feasible),
             "status": int(p.status)} for p in result.plans]
    x = result.x
    acc.feed_arrays(
        states=(steps, steps * dt_ns, x[:, 0], x[:, 1], x[:, 2], x[:, 3]), state_order=3 * steps,
        statuses=(k, k * dt_ns, result.h, result.slack, result.u, result.qp_status.astype(np.float64),
                  np.full(n_steps, -1.0), np.full(n_steps, np.nan)), status_order=3 * k + 2,
        references=refs, reference_order=[3 * p.i * n + 1 for p in result.plans])
    return acc.finish()
