"""What the figures of a run need, read in one pass over its bag and reduced as it is read (ROS-free);
and what the figures share: a run as they show it (:class:`Shown`), its targets and boundary
states, the guarantee classes' colours (imported by :mod:`fxts_analysis.plots` and
:mod:`fxts_analysis.plots_states`; the second imports nothing of the first).

A figure a few hundred pixels wide does not need 600,000 points a second of simulation: each
series is cut into as many buckets of time as the figure has pixel columns (or more), and each
bucket keeps only its first and last point and the points where each of its columns is smallest
and largest (an M4 reduction). A line through what is kept draws the same pixels as a line
through every point, and the extremes of every column are there; a series shorter than its
buckets is kept whole. The zoom of fig3 needs the full trajectory, but only around the periods it
shows: those windows (``[(i-1)T, iT + T/10]``) are kept at every step, and nothing else is.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fxts_analysis import bagread

if TYPE_CHECKING:
    from fxts_analysis.scenarios import Numbers

__all__ = ["CLASS_COLOURS", "FIGURE_FILES", "Envelope", "PlotData", "Shown", "boundary_state", "figure_head", "read",
           "targets", "zoom_periods"]

FIGURE_FILES = ("fig2.png", "fig3.png", "states.png", "periods.png", "guarantee.png")
"""The figures of a run, in the order they are listed (drawn by :data:`fxts_analysis.plots.FIGURES`)."""

CLASS_COLOURS = {"guaranteed": "tab:green", "observed": "gold", "violated": "tab:red"}
"""The guarantee classes' colours in every figure."""

NS_PER_S = 1_000_000_000
BUCKETS = 2400
"""Buckets of time per series: more than the pixel columns of any figure here (10 in at 110 dpi)."""
WINDOW_AFTER = 0.1
"""The zoom's window runs on past ``iT`` by this share of ``T``."""


class Envelope:
    """An M4 reduction of a time series fed in pieces (each piece sorted by time).

    ``t_end`` fixes the buckets (``[0, t_end]`` cut in ``buckets``); a point past it falls in the
    last one. What a bucket keeps: its first and last point and, for each column, its smallest and
    largest value with their times. The M4 of a union is among the M4 points of its parts, so the
    pieces are reduced as they come and once more at the end.
    """

    def __init__(self, t_end: float, buckets: int = BUCKETS) -> None:
        self.t_end = max(float(t_end), 1e-12)
        self.buckets = buckets
        self._t: list[np.ndarray] = []
        self._y: list[np.ndarray] = []
        self.points = 0
        """Points fed."""

    def _bucket(self, t: np.ndarray) -> np.ndarray:
        return np.clip((t / self.t_end * self.buckets).astype(np.int64), 0, self.buckets - 1)

    def _m4(self, t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self._bucket(t)
        if t.size <= 4 or np.all(np.diff(b) > 0):
            return t, y
        keep = np.zeros(t.size, dtype=bool)
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        lengths = np.diff(np.r_[starts, t.size])
        keep[starts] = True
        keep[starts + lengths - 1] = True
        for j in range(y.shape[1]):
            col = y[:, j]
            finite = np.isfinite(col)
            keep |= ~finite  # a gap stays a gap
            if not finite.all():
                col = np.where(finite, col, np.nan)
            with np.errstate(invalid="ignore"):
                lo = np.repeat(np.fmin.reduceat(col, starts), lengths)  # fmin: NaN only where all are
                hi = np.repeat(np.fmax.reduceat(col, starts), lengths)
            keep |= (col == lo) | (col == hi)  # the smallest and largest of each bucket (ties: all kept)
        return t[keep], y[keep]

    def add(self, t: np.ndarray, y: np.ndarray) -> None:
        """Points at times ``t`` [s] (sorted), values ``y`` (one row each)."""
        if not len(t):
            return
        y = np.asarray(y, dtype=float).reshape(len(t), -1)
        self.points += len(t)
        t2, y2 = self._m4(np.asarray(t, dtype=float), y)
        self._t.append(t2)
        self._y.append(y2)

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, y)`` of what is kept, in time order."""
        if not self._t:
            return np.zeros(0), np.zeros((0, 1))
        t, y = np.concatenate(self._t), np.concatenate(self._y)
        order = np.argsort(t, kind="stable")
        t, y = self._m4(t[order], y[order])
        self._t, self._y = [t], [y]
        return t, y


@dataclass
class PlotData:
    """A run as the figures draw it: reduced series, every plan, the zoom windows at full rate."""

    t_end: float
    """Simulated time of the last state [s]."""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """States: times [s] and values (rows ``p, v, θ, ω``), M4-reduced."""
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    status_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    h: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cmd_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    references: dict[int, dict[str, Any]] = field(default_factory=dict)
    """Every plan by the period it was made at (``z_target``, ``z_reset``, ``u_m``, ``feasible``)."""
    windows: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """``{i: (t, x)}``: the states of ``[(i-1)T, iT + T/10]`` at every step, for the zoom."""
    boundary: dict[int, np.ndarray] = field(default_factory=dict)
    """``{i: x(iT)}`` from the summary's records."""
    points: dict[str, int] = field(default_factory=dict)
    """Points read per series (before the reduction)."""

    @property
    def reduced(self) -> bool:
        return any(n > len(getattr(self, k)) for k, n in (("t", self.points.get("state", 0)),
                                                           ("status_t", self.points.get("status", 0))))


def zoom_periods(summary: dict[str, Any]) -> dict[str, int | None]:
    """The periods fig3 zooms on: ``worst`` (the largest ``||x(iT) - z_i|| / c``) and ``deciding`` (the
    first that fails: ends outside ``C_i`` or ``X_T``; else the worst)."""
    periods = [p for p in summary.get("periods", []) if p.get("dist_to_target") is not None]
    worst = int(max(periods, key=lambda p: p["dist_to_target"])["i"]) if periods else None
    failed = [int(p["i"]) for p in periods if not (p["within_c"] and p["x_in_XT"])]
    return {"worst": worst, "deciding": min(failed) if failed else worst}


def from_arrays(t_end: float, *, t: np.ndarray, x: np.ndarray, status_t: np.ndarray | None = None,
                h: np.ndarray | None = None, cmd_t: np.ndarray | None = None, u: np.ndarray | None = None,
                u_m: np.ndarray | None = None, references: dict[int, dict[str, Any]] | None = None,
                period_s: float | None = None, summary: dict[str, Any] | None = None,
                buckets: int = BUCKETS) -> PlotData:
    """The same reduction of series already in memory (the single-process loop's)."""
    data = PlotData(t_end=t_end, references=dict(references or {}))
    env = Envelope(t_end, buckets)
    env.add(t, x)
    data.t, data.x = env.result()
    data.points["state"] = env.points
    if status_t is not None and h is not None:
        env = Envelope(t_end, buckets)
        env.add(status_t, h)
        data.status_t, hh = env.result()
        data.h = hh[:, 0]
        data.points["status"] = env.points
    if cmd_t is not None and u is not None:
        env = Envelope(t_end, buckets)
        env.add(cmd_t, np.column_stack((u, u_m if u_m is not None else np.full(len(u), np.nan))))
        data.cmd_t, uu = env.result()
        data.u, data.u_m = uu[:, 0], uu[:, 1]
        data.points["command"] = env.points
    if summary is not None and period_s is not None:
        _boundaries(data, summary)
        for i in {v for v in zoom_periods(summary).values() if v is not None}:
            lo, hi = (i - 1) * period_s, (i + WINDOW_AFTER) * period_s
            sel = (t >= lo - 1e-12) & (t <= hi + 1e-12)
            data.windows[i] = (t[sel], x[sel])
    return data


def _boundaries(data: PlotData, summary: dict[str, Any]) -> None:
    for p in summary.get("periods", []):
        if p.get("x_end") is not None:
            data.boundary[int(p["i"])] = np.asarray(p["x_end"], dtype=float)


def read(bag: str | Path, summary: dict[str, Any], *, namespace: str = "/",
         progress: Callable[[int, int], None] | None = None, buckets: int = BUCKETS,
         windows: Iterable[int] | None = None) -> PlotData:
    """The figures' data of the run recorded at ``bag`` with its ``summary`` (one pass)."""
    from fxts_analysis.summary import _merge, run_topics  # noqa: PLC0415

    state_t, voltage_t, reference_t, status_t = run_topics(namespace)
    period_s = float(summary["parameters"]["period_s"])
    t_end = float(summary.get("sim_time_s") or 0.0) or period_s
    data = PlotData(t_end=t_end)
    _boundaries(data, summary)
    wanted = sorted(set(windows) if windows is not None else
                    {v for v in zoom_periods(summary).values() if v is not None})
    spans = {i: ((i - 1) * period_s - 1e-12, (i + WINDOW_AFTER) * period_s + 1e-12) for i in wanted}
    win_parts: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {i: [] for i in wanted}
    env_x, env_h, env_u = Envelope(t_end, buckets), Envelope(t_end, buckets), Envelope(t_end, buckets)
    index = bagread.open_index(bag)
    last_step = -1
    fields = {state_t: ("step", "p", "v", "theta", "omega"), voltage_t: ("step", "u", "u_m"), status_t: ("step", "h")}
    for batch in bagread.iter_batches(index, [state_t, voltage_t, reference_t, status_t], progress=progress,
                                      fields=fields):
        st = _merge(batch.fixed.get(state_t), batch.decoded.get(state_t, []), ("step", "t_ns", "p", "v", "theta", "omega"))
        if st is not None:
            q = st["p"] + st["v"] + st["theta"] + st["omega"]
            ok = st["plant"] & ((q - q) == 0.0)
            st = {k: v[ok] for k, v in st.items()}
            order = np.argsort(st["step"], kind="stable")
            steps = st["step"][order].astype(np.int64)
            _u, first = np.unique(steps, return_index=True)
            order = order[first][steps[first] > last_step]  # once per step, the first recorded
            if order.size:
                last_step = int(st["step"][order][-1])
            t = st["t_ns"][order] / NS_PER_S
            x = np.column_stack([st[k][order] for k in ("p", "v", "theta", "omega")])
            env_x.add(t, x)
            for i, (lo, hi) in spans.items():
                sel = (t >= lo) & (t <= hi)
                if sel.any():
                    win_parts[i].append((t[sel], x[sel]))
        ss = _merge(batch.fixed.get(status_t), batch.decoded.get(status_t, []), ("step", "t_ns", "h"))
        if ss is not None and ss["step"].size:
            order = np.argsort(ss["t_ns"], kind="stable")
            env_h.add(ss["t_ns"][order] / NS_PER_S, ss["h"][order])
        cmd = _merge(batch.fixed.get(voltage_t), batch.decoded.get(voltage_t, []), ("step", "t_ns", "u", "u_m"))
        if cmd is not None and cmd["step"].size:
            cmd = {k: v[cmd["plant"]] for k, v in cmd.items()}
            order = np.argsort(cmd["step"], kind="stable")
            dt_s = float(summary["parameters"]["dt_s"])
            env_u.add(cmd["step"][order] * dt_s, np.column_stack((cmd["u"][order], cmd["u_m"][order])))
        for _k, m in batch.decoded.get(reference_t, []):
            if m.header.frame_id in bagread.PLANT_FRAMES and int(m.period) not in data.references:
                data.references[int(m.period)] = {
                    "period": int(m.period), "z_reset": [float(v) for v in m.z_reset],
                    "z_target": [float(v) for v in m.z_target], "u_m": float(m.u_m), "feasible": bool(m.feasible)}
    data.t, data.x = env_x.result()
    data.status_t, h = env_h.result()
    data.h = h[:, 0] if h.size else np.zeros(0)
    data.cmd_t, uu = env_u.result()
    data.u, data.u_m = (uu[:, 0], uu[:, 1]) if uu.size else (np.zeros(0), np.zeros(0))
    data.points = {"state": env_x.points, "status": env_h.points, "command": env_u.points}
    for i, parts in win_parts.items():
        if parts:
            t = np.concatenate([p[0] for p in parts])
            x = np.concatenate([p[1] for p in parts])
            order = np.argsort(t, kind="stable")
            data.windows[i] = (t[order], x[order])
    return data


@dataclass
class Shown:
    """One run as the figures show it: its data, its summary, a label and a colour."""

    data: PlotData
    numbers: Numbers
    summary: dict[str, Any]
    label: str = ""
    color: str = "tab:blue"


def targets(data: PlotData, numbers: Numbers) -> list[tuple[int, float, np.ndarray]]:
    """``(i, iT, z_i)`` for every period whose target is known (z_i from the plan made at (i-1)T)."""
    out = []
    for period, ref in sorted(data.references.items()):
        i = period + 1
        t = i * numbers.period_s
        if t <= data.t_end + 1e-12:
            out.append((i, t, np.asarray(ref["z_target"], dtype=float)))
    return out


def boundary_state(data: PlotData, i: int) -> np.ndarray | None:
    """``x(iT)`` (None when it is not in the run)."""
    return data.boundary.get(i)


def figure_head(numbers: Numbers, data: PlotData, summary: dict[str, Any]) -> str:
    """The first words of every figure's title: the scenario, the low level, the mode and T, c, d."""
    head = (f"{numbers.name}: controller {numbers.controller_mode}, {summary.get('mode') or ''}, "
            f"T = {numbers.period_s:g} s, c = {numbers.c:g}, d = {numbers.d:g}").replace(", ,", ",")
    if data.reduced:
        head += " (series drawn as each pixel column's extremes)"
    return head
