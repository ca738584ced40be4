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

__all__ = ["LaterProgress", "figures_and_report", "summary_of_run"]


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
    """``fig2.png``, ``fig3.png``, ``states.png``, ``periods.png``, ``guarantee.png`` and ``report.md``."""
    from fxts_analysis import plot_data, plots, report  # noqa: PLC0415 - matplotlib is slow to import

    progress = LaterProgress("figures", prefix=prefix)
    try:
        data = plot_data.read(bag, result, namespace=namespace, progress=progress)
    finally:
        progress.close()
    files = plots.run_plots(data, numbers, out, result)
    return files, report.write_report(out, result, files)
