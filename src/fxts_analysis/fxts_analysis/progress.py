"""Progress of ``run`` and ``sweep``: a bar on a terminal, plain lines elsewhere (ROS-free).

On a terminal (the stream's ``isatty()``) a tqdm bar shows how far the run is (simulated time,
or runs done), what the caller adds (real-time factor, messages recorded, ...) and the time left.
Anywhere else (CI, pipes, log files) the same facts go out as one line at most every
``line_every_s`` of wall time, and only when the count moved since the previous line: a finished
run that is shutting down prints nothing more, instead of repeating its last count. A wait
(``waiting``) is said once per wait, however long it lasts.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress", "RateWindow"]


def _clock_text(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 1:
        return "<1 s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes} min {secs:02d} s" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


class Progress:
    """How far a task is, for a person watching ``stream``.

    Args:
        total: the count at which the task is done (simulated seconds, runs).
        label: what the count is, printed as ``label = count`` (``t``; empty: the count alone).
        unit: the count's unit as printed after the total (``s sim``, ``runs``).
        count_text: formats a count (``f"{n:.3f}"`` for seconds, ``str`` of an int for runs).
        total_text: the total as printed (default: ``count_text(total)``).
        stream: where it goes (default stdout); a terminal gets the bar.
        line_every_s: at most one plain line per this many seconds of wall time.
        prefix: put before each plain line and message (``[launch] ``).
        tty: force bar (True) or lines (False); None: ``stream.isatty()``.
        clock: the wall clock (``time.monotonic``; tests give their own).
    """

    def __init__(self, total: float, *, label: str, unit: str, count_text: Callable[[float], str] = str,
                 total_text: str | None = None,
                 stream: TextIO | None = None, line_every_s: float = 1.0, prefix: str = "",
                 tty: bool | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.total = total
        self.label, self.unit, self.count_text = label, unit, count_text
        self.total_text = total_text if total_text is not None else count_text(total)
        self.stream = stream if stream is not None else sys.stdout
        self.line_every_s = line_every_s
        self.prefix = prefix
        self.clock = clock
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty()) if tty is None else tty
        self._bar: tqdm | None = None
        self._waiting: str | None = None
        self._started: tuple[float, float] | None = None  # (wall, count) of the first update
        self._last_line: tuple[float, float] | None = None  # (wall, count) of the last plain line
        self._latest: tuple[float, str] | None = None  # (count, info) of the last update

    # What the caller reports.

    def waiting(self, text: str) -> None:
        """The task waits for something (said once until :meth:`update` reports progress)."""
        if self._waiting == text:
            return
        self._waiting = text
        if self.tty:
            self._ensure_bar(text).set_description_str(text, refresh=True)
        else:
            self._print(f"{self.prefix}{text}")

    def update(self, count: float, info: str = "") -> None:
        """The count is now ``count``; ``info`` says the rest (``real-time factor 0.98, ...``)."""
        now = self.clock()
        self._latest = (count, info)
        if self._started is None:
            self._started = (now, count)
        if self._waiting is not None:
            self._waiting = None
        if self.tty:
            bar = self._ensure_bar()
            bar.n = min(count, self.total)
            bar.set_description_str(self._count_line(count, info), refresh=False)
            bar.refresh()
            return
        # One line per line_every_s at most, counted from the first update, and only once the
        # count has moved since the previous line (or since the first update).
        last = self._last_line or self._started
        if now - last[0] < self.line_every_s or count == last[1]:
            return
        self._last_line = (now, count)
        left = self.seconds_left(count)
        tail = f"   {_clock_text(left)} left" if left is not None and count < self.total else ""
        self._print(f"{self.prefix}{self._count_line(count, info)}{tail}")

    def _count_line(self, count: float, info: str) -> str:
        sep = "   " if info else ""
        name = f"{self.label} = " if self.label else ""
        return f"{name}{self.count_text(count)} / {self.total_text} {self.unit}{sep}{info}"

    def seconds_left(self, count: float) -> float | None:
        """Wall time left at the average speed since the first update (None: no speed yet)."""
        if self._started is None:
            return None
        wall0, count0 = self._started
        elapsed, done = self.clock() - wall0, count - count0
        if elapsed <= 0 or done <= 0:
            return None
        return (self.total - count) * elapsed / done

    def message(self, text: str) -> None:
        """A line of its own (above the bar on a terminal)."""
        if self._bar is not None:
            self._bar.write(f"{self.prefix}{text}", file=self.stream)
        else:
            self._print(f"{self.prefix}{text}")

    def close(self) -> None:
        """End the bar (it stays on screen as it last was); off a terminal, say the last count once
        if no line has said it yet (a task that ended between two lines)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self._latest is not None and self._started is not None:
            count, info = self._latest
            said = self._last_line[1] if self._last_line is not None else self._started[1]
            if count != said:
                self._last_line = (self.clock(), count)
                self._print(f"{self.prefix}{self._count_line(count, info)}")

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # Output.

    def _ensure_bar(self, desc: str = "") -> tqdm:
        if self._bar is None:
            # The count and the caller's facts go in the description (tqdm's own n_fmt would print
            # a float count with all its digits); the bar adds the percentage and the time left.
            # The size at the start; a terminal that reports none (a fresh pty says 0 x 0, and
            # tqdm then draws nothing) gets 100 x 24.
            size = shutil.get_terminal_size((100, 24))
            self._bar = tqdm(total=self.total, file=self.stream, desc=desc or self.label, ncols=size.columns,
                             nrows=size.lines, leave=True,
                             mininterval=0.2, bar_format="{desc} |{bar}| {percentage:3.0f}% [{elapsed}<{remaining}]")
        return self._bar

    def _print(self, text: str) -> None:
        print(text, file=self.stream, flush=True)


class RateWindow:
    """Speed of a count (simulated over wall time) across its last ``span_s`` of movement.

    Samples where the count did not move are not kept: once a run has finished its count stands
    still, and its speed stays the last one measured instead of falling towards 0.
    """

    def __init__(self, span_s: float = 1.0) -> None:
        self.span_s = span_s
        self.samples: list[tuple[float, float]] = []

    def add(self, wall: float, count: float) -> float | None:
        """Add a sample; the speed over the window (None until the count has moved)."""
        if not self.samples or count != self.samples[-1][1]:
            self.samples.append((wall, count))
        while len(self.samples) > 2 and self.samples[-1][0] - self.samples[1][0] >= self.span_s:
            self.samples.pop(0)
        return self.rate()

    def rate(self) -> float | None:
        """The speed over the window as it stands (None: fewer than two samples)."""
        if len(self.samples) < 2:
            return None
        (w0, c0), (w1, c1) = self.samples[0], self.samples[-1]
        return (c1 - c0) / (w1 - w0) if w1 > w0 else None
