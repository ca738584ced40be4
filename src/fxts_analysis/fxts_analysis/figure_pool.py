"""Figures drawn side by side, in worker processes that have matplotlib imported before they are needed.

matplotlib draws a figure on one core, and most of it is text layout (tick labels, legends,
``tight_layout``), not the data, which comes reduced to each pixel column's extremes. A run's five
figures took 8.4 s one after the other on a 2-core machine, the 3-D figure alone 2.3 s, after 1.5 s
of importing matplotlib.

So the figures of a run are drawn by a pool of processes (one a core) forked from multiprocessing's
*fork server*: a clean, single-threaded process started with the figures' modules imported
(:func:`warm`, which the launcher calls as the graph starts, so that the import is done by the time
the run ends; the launcher itself never imports matplotlib). Each figure is one call,
``("module:function", args)``, whose arguments (the reduced series) are pickled to a worker and whose
result (the file's path) comes back.

Drawn one after the other, in this process, when one worker is asked for (``workers=1``, or
``FXTS_FIGURE_WORKERS=1`` in the environment), when the machine has one core, or where there is no
fork server (Windows).
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
from collections.abc import Sequence
from typing import Any

__all__ = ["ENV", "Call", "default_workers", "run", "warm"]

ENV = "FXTS_FIGURE_WORKERS"
"""How many processes draw figures at once (default: one a core)."""

Call = tuple[str, tuple[Any, ...]]
"""``("module:function", args)``: ``function(*args)`` draws one figure and returns what it wrote."""

_WARMED: set[str] = set()


def default_workers() -> int:
    """``FXTS_FIGURE_WORKERS`` if set (a whole number >= 1), else the cores this process may use."""
    text = os.environ.get(ENV, "").strip()
    if text:
        n = int(text) if text.isdigit() else 0
        if n < 1:
            msg = f"{ENV} must be a whole number >= 1, got {text!r}"
            raise ValueError(msg)
        return n
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _parallel(workers: int) -> bool:
    return workers > 1 and "forkserver" in multiprocessing.get_all_start_methods()


def warm(modules: Sequence[str], *, workers: int | None = None) -> None:
    """Start the fork server with ``modules`` imported (in the background: this returns at once), so
    that the workers of a later :func:`run` fork with them loaded. Nothing when drawing is serial."""
    if not _parallel(workers if workers is not None else default_workers()) or _WARMED.issuperset(modules):
        return
    from multiprocessing import forkserver  # noqa: PLC0415

    _WARMED.update(modules)
    multiprocessing.get_context("forkserver").set_forkserver_preload(sorted(_WARMED))
    forkserver.ensure_running()


def run(calls: Sequence[Call], *, workers: int | None = None) -> list[Any]:
    """Make every call, ``workers`` at a time (default :func:`default_workers`); the results in order."""
    n = min(workers if workers is not None else default_workers(), len(calls))
    if not _parallel(n):
        return [_call(c) for c in calls]
    warm(sorted({target.partition(":")[0] for target, _ in calls}), workers=n)
    # Leaving the block terminates the workers: an interrupted run does not wait for its figures.
    with multiprocessing.get_context("forkserver").Pool(n) as pool:
        return pool.map(_call, calls, chunksize=1)


def _call(call: Call) -> Any:
    target, args = call
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)(*args)
