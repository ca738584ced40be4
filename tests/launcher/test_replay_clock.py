"""Replay pacing: by log time (the recorder's wall-clock receive time) or by the recorded /clock."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from conftest import LAUNCH, PY, ROOT
from mcap.writer import Writer

from fxts_bag import msgdefs

S = 1_000_000_000
N = 5
LOG_STEP_NS = S // 2  # recorded 0.5 s of wall time apart (a slow lockstep run) ...
SIM_STEP_NS = S // 100  # ... for 0.01 s of simulated time each


def _clock_cdr(t_ns: int) -> bytes:
    return b"\x00\x01\x00\x00" + (t_ns // S).to_bytes(4, "little", signed=True) + (t_ns % S).to_bytes(4, "little")


def _bag(path: Path, *, with_clock: bool = True) -> Path:
    topic, type_name = ("/clock", "rosgraph_msgs/msg/Clock") if with_clock else ("/other", "rosgraph_msgs/msg/Clock")
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        schema = w.register_schema(type_name, "ros2msg", msgdefs.schema_text(type_name).encode())
        ch = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schema)
        for k in range(N):
            log = 10 * S + k * LOG_STEP_NS
            w.add_message(ch, log_time=log, publish_time=log, data=_clock_cdr(k * SIM_STEP_NS), sequence=k)
        w.finish()
    return path


def _replay(bag: Path, domain_id: int, *extra: str) -> tuple[subprocess.CompletedProcess[str], float]:
    cp = subprocess.run([PY, str(LAUNCH), "replay", str(bag), "--rate", "1", "--domain-id", str(domain_id), *extra],
                        cwd=ROOT, capture_output=True, text=True, timeout=60)
    m = re.search(r"done: (\d+) messages in ([\d.]+) s", cp.stdout)
    return cp, float(m.group(2)) if m else float("nan")


# The replay sleeps until each message is due, so its duration is at least the paced span (an
# unpaced replay takes about a millisecond); the upper bounds are a safety net for a loaded
# machine that still tells the two clocks apart (0.04 s against 2 s).
@pytest.mark.parametrize(("clock", "low_s", "high_s"), [
    ("log", (N - 1) * LOG_STEP_NS / S, 10.0),  # the recording's wall speed: 2 s
    ("sim", (N - 1) * SIM_STEP_NS / S, 1.0),  # simulated time at real-time speed: 0.04 s
])
def test_replay_paces_by_the_chosen_clock(tmp_path: Path, domain_id: int, clock: str, low_s: float,
                                          high_s: float) -> None:
    bag = _bag(tmp_path / "run.mcap")
    args = () if clock == "log" else ("--clock", "sim")  # log is the default
    cp, seconds = _replay(bag, domain_id, *args)
    assert cp.returncode == 0, cp.stderr
    assert f"done: {N} messages" in cp.stdout
    assert low_s <= seconds < high_s, cp.stdout


def test_clock_sim_without_clock_in_the_bag_exits_2(tmp_path: Path, domain_id: int) -> None:
    cp, _ = _replay(_bag(tmp_path / "run.mcap", with_clock=False), domain_id, "--clock", "sim")
    assert cp.returncode == 2
    assert "--clock sim needs /clock" in cp.stderr
