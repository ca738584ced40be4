"""Progress of ``run`` and ``sweep``: a bar on a terminal, a line a second elsewhere, nothing stale.

The module is tested with its terminal detection faked (a stream whose ``isatty()`` says so) and
a clock of the test's own; ``launch.py run`` itself once in a pseudo-terminal and once in a pipe.
"""

from __future__ import annotations

import io
import os
import pty
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fxts_analysis.progress import Progress, RateWindow

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch.py"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _plain(stream: io.StringIO, clock: _Clock) -> Progress:
    return Progress(2.0, label="t", unit="s sim", count_text=lambda v: f"{v:.3f}", total_text="2",
                    stream=stream, prefix="[launch] ", clock=clock)


def test_off_a_terminal_one_line_a_second_and_only_when_the_count_moved() -> None:
    out, clock = io.StringIO(), _Clock()
    p = _plain(out, clock)
    for _ in range(6):  # a long wait is said once
        p.waiting("waiting for the graph to connect")
        clock.t += 1.0
    for k in range(1, 21):  # 0.1 s simulated per 0.25 s of wall time: a real-time factor of 0.4
        clock.t += 0.25
        p.update(0.1 * k, "real-time factor 0.40")
    for _ in range(5):  # finished, shutting down: the count no longer moves
        clock.t += 1.0
        p.update(2.0, "real-time factor 0.40")
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "[launch] waiting for the graph to connect"
    assert sum("waiting" in line for line in lines) == 1
    counts = [float(m) for m in re.findall(r"^\[launch\] t = ([\d.]+) / 2 s sim", out.getvalue(), re.M)]
    assert counts == sorted(set(counts)) and len(counts) == len(lines) - 1, lines  # no count printed twice
    assert 4 <= len(counts) <= 5 and counts[-1] == 2.0, lines  # 5 s of progress, a line a second
    assert sum("t = 2.000" in line for line in lines) == 1  # a finished run's count is said once
    # Time left at the average speed since the first update (t = 0.1): at t = 0.5, 1 s later,
    # 1.5 s sim more take 3.75 s.
    assert "[launch] t = 0.500 / 2 s sim   real-time factor 0.40   4 s left" in lines, lines


def test_a_task_that_ends_between_two_lines_says_its_last_count_once_at_the_end() -> None:
    out, clock = io.StringIO(), _Clock()
    p = Progress(8, label="", unit="runs", stream=out, line_every_s=5.0, prefix="[sweep] ", clock=clock)
    p.update(0)
    for k in range(1, 9):
        clock.t += 1.0
        p.update(k, f"safe so far {k}")
    p.close()
    p.close()
    assert out.getvalue().splitlines() == ["[sweep] 5 / 8 runs   safe so far 5   3 s left", "[sweep] 8 / 8 runs   safe so far 8"]


def test_the_speed_of_a_finished_run_stays_the_last_one_measured() -> None:
    rate = RateWindow(span_s=1.0)
    assert rate.add(0.0, 0.0) is None
    for k in range(1, 11):  # 0.5 s simulated per second
        assert rate.add(0.2 * k, 0.1 * k) == pytest.approx(0.5)
    for k in range(11, 30):  # finished: the count stands still while the graph shuts down
        assert rate.add(0.2 * k, 1.0) == pytest.approx(0.5)


def test_a_wait_after_progress_is_said_again_once() -> None:
    out, clock = io.StringIO(), _Clock()
    p = _plain(out, clock)
    p.waiting("waiting for the graph to connect")
    p.update(0.0)
    p.waiting("waiting for the graph to connect")
    p.waiting("waiting for the graph to connect")
    assert out.getvalue().count("waiting") == 2


def test_on_a_terminal_a_bar_with_the_count_the_facts_and_the_time_left() -> None:
    out, clock = _Terminal(), _Clock()
    p = _plain(out, clock)
    p.waiting("waiting for the graph to connect")
    for k in range(1, 11):
        clock.t += 0.1
        p.update(0.2 * k, "real-time factor 0.98, 1,000 messages recorded")
    p.message("a line of its own")
    p.close()
    text = out.getvalue()
    assert "\r" in text and "[launch] t = " not in text  # redrawn in place, not plain lines
    assert text.startswith("\rwaiting for the graph to connect |")
    last = text.rsplit("\r", 1)[-1]
    assert re.search(r"t = 2\.000 / 2 s sim   real-time factor 0\.98, 1,000 messages recorded \|[█#]+\| 100% \[", last), text
    assert "[launch] a line of its own\n" in text


def _run_in_pty(argv: list[str], timeout_s: float) -> tuple[int, str]:
    pid, fd = pty.fork()
    if pid == 0:  # the child: its stdout is the pseudo-terminal
        os.chdir(ROOT)
        os.execv(argv[0], argv)
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if not ready:
            continue
        try:
            data = os.read(fd, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    _, status = os.waitpid(pid, 0)
    os.close(fd)
    return os.waitstatus_to_exitcode(status), b"".join(chunks).decode(errors="replace")


def test_run_draws_a_bar_on_a_terminal_and_prints_lines_into_a_pipe(tmp_path: Path) -> None:
    args = ["run", "--scenario", "paper1", "--duration", "2", "--no-plots"]
    code, text = _run_in_pty([sys.executable, str(LAUNCH), *args, "--out", str(tmp_path / "tty")], 180)
    assert code == 0, text
    assert re.search(r"t = \d\.\d{3} / 2 s sim .*\|[█▏▎▍▌▋▊▉ ]+\| +\d+% \[", text), text
    assert not re.search(r"^\[launch\] t = ", text, re.M), text  # no plain progress lines on a terminal
    piped = subprocess.run([sys.executable, str(LAUNCH), *args, "--out", str(tmp_path / "pipe")], cwd=ROOT,
                           capture_output=True, text=True, timeout=180)
    assert piped.returncode == 0, piped.stderr
    lines = piped.stdout.splitlines()
    assert "\r" not in piped.stdout and "█" not in piped.stdout
    assert sum("waiting for the graph" in line for line in lines) <= 1, piped.stdout
    counts = re.findall(r"^\[launch\] t = ([\d.]+) / 2 s sim", piped.stdout, re.M)
    assert counts == sorted(set(counts), key=float), piped.stdout  # none repeated
    assert "real-time factor 0.00" not in piped.stdout, piped.stdout
