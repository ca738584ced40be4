"""SIGINT and SIGTERM as a request to stop in order, for every fxts process (nodes and launcher).

rclpy's own handlers would shut the context down at once, after which nothing can be published;
a process that must finish cleanly (final diagnostics, a finalised bag) installs these instead
and looks at :attr:`StopSignals.requested` between steps. The previous handlers come back on exit.
"""

from __future__ import annotations

import signal
from typing import Any

__all__ = ["StopSignals"]


class StopSignals:
    """A context manager: inside it SIGINT/SIGTERM set :attr:`requested` instead of raising."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""
        self._old: dict[int, Any] = {}

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.signal_name = signal.Signals(signum).name

    def __enter__(self) -> StopSignals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *_exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()
