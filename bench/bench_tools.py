"""What an outside ROS tool costs the composed loop: lockstep with and without one, side by side.

The tool is the test suite's slow reliable subscriber (``tests/reliability/slow_subscriber.py``:
KEEP_ALL, one message taken every 20 ms, on /segway/state and /clock), a process of its own on the
run's domain, subscribed before the run starts: the worst reader a user can attach. The loop may
lose nothing for it and wait for nothing; what it costs is the writer's extra work (every sample
sent once more, the reader's acknowledgements and repair requests answered) and the tool's own
CPU on a two-core machine. Paper1, 5 s simulated, composed, recording on; the variants interleaved
repeat by repeat, medians.
"""

from __future__ import annotations

import contextlib
import json
import statistics
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from bench import bench_graph
from fxts_bringup.processes import ros_env
from fxts_ros.domain import reserve_domain_id

__all__ = ["run"]

ROOT = Path(__file__).resolve().parent.parent
TOOL = ROOT / "tests" / "reliability" / "slow_subscriber.py"


def _free_domain() -> int:
    """An id free now; released at once so that the run can take it (the tool does not lock)."""
    with reserve_domain_id() as domain:
        return domain


@contextlib.contextmanager
def _slow_tool(domain: int) -> Iterator[dict]:
    """The slow subscriber on ``domain``, subscribed; yields what it counted once stopped."""
    proc = subprocess.Popen([sys.executable, str(TOOL), "600", "--on-go"], env=ros_env(domain),
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    got: dict = {}
    try:
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the slow subscriber did not start")
        proc.stdin.write("go\n")
        proc.stdin.flush()
        if proc.stdout.readline().strip() != "subscribed":
            raise RuntimeError("the slow subscriber did not subscribe")
        yield got
        proc.send_signal(2)
        got.update(json.loads(proc.communicate(timeout=30)[0].strip().splitlines()[-1]))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _with_tool() -> dict:
    domain = _free_domain()
    with _slow_tool(domain) as got:
        result = bench_graph.lockstep_run(("--domain-id", str(domain)), bench_graph.COMPOSED_S)
    result["tool_received_states"] = got.get("states")
    return result


def run(*, repeats: int = 3) -> dict:
    """Lockstep composed alone and with the slow tool attached, interleaved; medians and their ratio."""
    variants = {"without": lambda: bench_graph.lockstep_run((), bench_graph.COMPOSED_S), "slow tool": _with_tool}
    runs: dict[str, list[dict]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, measure in variants.items():
            runs[name].append(measure())
    med = {name: statistics.median(r["exchanges_per_s"] for r in rs) for name, rs in runs.items()}
    return {
        "exchanges_per_s": med,
        "slow_tool_over_without": med["slow tool"] / med["without"],
        "ratios_per_repeat": [w["exchanges_per_s"] / a["exchanges_per_s"]
                              for a, w in zip(runs["without"], runs["slow tool"], strict=True)],
        "all_recorded": all(r["all_recorded"] for rs in runs.values() for r in rs),
        "tool_received_states": [r["tool_received_states"] for r in runs["slow tool"]],
        "runs": runs,
    }


if __name__ == "__main__":
    # python -m bench.bench_tools [REPEATS]: this benchmark alone, as JSON
    print(json.dumps(run(repeats=int((sys.argv[1:2] or ["3"])[0])), indent=2))
