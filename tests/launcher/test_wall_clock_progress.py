"""A realtime run that falls behind the wall clock says so in its progress line, as it goes."""

from __future__ import annotations

from fxts_bringup.launcher import WallClock


def test_the_progress_says_how_far_behind_the_wall_clock_a_realtime_run_is() -> None:
    wall = WallClock(realtime=True)
    assert wall.text(10.0, 1.0) == ""  # the first status is the reference
    assert wall.text(11.0, 1.995) == ""  # 5 ms: a few steps' jitter, not falling behind
    assert wall.text(12.0, 2.5) == ", 500 ms behind the wall clock"
    assert WallClock(realtime=False).text(12.0, 0.1) == ""  # lockstep runs on simulated time
