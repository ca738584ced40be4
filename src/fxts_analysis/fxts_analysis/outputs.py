"""What follows a run: its summary, figures and report, with progress while they take time (ROS-free).

:func:`summary_of_run` checks the guarantee against the run's own controller parameters (its
``params.yaml``), takes the records a node accumulated during the run when there are some, and
else runs the accumulator over the bag. :func:`figures_and_report` reads what the figures need in
one pass over the bag (:mod:`fxts_analysis.plot_data`) and writes them and ``report.md``. Anything
that takes more than a second shows its progress (:mod:`fxts_analysis.progress`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fxts_analysis.guarantee import Premises
from fxts_analysis.period_stats import RunStats
from fxts_analysis.progress import Progress
from fxts_analysis.scenarios import Numbers

__all__ = ["FIGURE_DRAWER", "LaterProgress", "figures_and_report", "summary_of_run", "warm_figures"]


class LaterProgress:
    """A :class:`Progress` that appears only once its task has taken ``after_s`` of wall time."""

    def __init__(self, what: str, *, after_s: float = 1.0, prefix: str = "[launch] ", stream: Any = None,
                 tty: bool | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.what, self.after_s, self.prefix, self.stream, self.tty, self.clock = what, after_s, prefix, stream, tty, clock
        self.t0 = clock()
        self.bar: Progress | None = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if self.clock() - self.t0 < self.after_s or done >= total:
                return
            self.bar = Progress(total, label=self.what, unit="chunks of the bag", prefix=self.prefix,
                                stream=self.stream, tty=self.tty, clock=self.clock)
            self.bar.update(0)
        self.bar.update(done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def summary_of_run(bag: Path, out: Path, numbers: Numbers, *, wall_time_s: float | None, aborted: str | None,
                   composition: dict[str, list[str]] | None, namespace: str = "/", stats: RunStats | None = None,
                   premises: Premises | None = None, prefix: str = "[launch] ") -> dict[str, Any]:
    """``summary.json`` of the run in ``out`` recorded at ``bag`` (``stats``: a node's records)."""
    from fxts_analysis import summary  # noqa: PLC0415

    premises = premises if premises is not None else Premises.for_run(out, numbers)
    progress = LaterProgress("summary", prefix=prefix)
    try:
        return summary.summarize(bag, numbers, wall_time_s=wall_time_s, aborted=aborted, composition=composition,
                                 namespace=namespace, premises=premises, stats=stats, progress=progress)
    finally:
        progress.close()


def figures_and_report(bag: Path, out: Path, numbers: Numbers, result: dict[str, Any], *, namespace: str = "/",
                       prefix: str = "[launch] ") -> tuple[list[Path], Path]:
    """``fig2.png``, ``fig3.png``, ``states.png``, ``periods.png``, ``guarantee.png`` and ``report.md``.

    The figures are drawn side by side by :mod:`fxts_analysis.figure_pool`'s workers, which have
    matplotlib imported; this process reads the bag and never imports matplotlib."""
    from fxts_analysis import figure_pool, plot_data, report  # noqa: PLC0415 - numpy only after the run

    progress = LaterProgress("figures", prefix=prefix)
    try:
        data = plot_data.read(bag, result, namespace=namespace, progress=progress)
    finally:
        progress.close()
    shown = plot_data.Shown(data, numbers, result)
    head = plot_data.figure_head(numbers, data, result)
    files = figure_pool.run([(FIGURE_DRAWER, (name, shown, head, out / name)) for name in plot_data.FIGURE_FILES])
    return files, report.write_report(out, result, files)


FIGURE_DRAWER = "fxts_analysis.plots:draw"
"""What draws one figure of a run (in a worker of :mod:`fxts_analysis.figure_pool`)."""


def warm_figures() -> None:
    """Have the figures' workers import matplotlib now, in the background (the launcher calls it as
    the graph starts, so that drawing starts at once when the run ends)."""
    from fxts_analysis import figure_pool  # noqa: PLC0415

    figure_pool.warm([FIGURE_DRAWER.partition(":")[0]])
