"""The graph across two hosts: the planner on one, the rest of the run on the other.

Two network namespaces joined by a veth pair stand for two machines (only addresses inside those
namespaces are used; both are deleted afterwards). In one, ``launch.py node fxts_planner
--manual --peer A`` waits, unconfigured; in the other, ``launch.py run --remote fxts_planner
--peer B`` starts the rest, waits for the planner, sets its parameters and drives its lifecycle.
The lockstep trajectory recorded must be the one a single-host run records, bit for bit.

Only what the planner needs crosses: the plant's boundary states (one per period), not the 10 kHz
state stream. The packets on the link are counted, and compared with a run whose planner reads the
full state stream (remapped, as a planner dropped onto another robot's odometry would).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from fxts_bringup.processes import ros_env
from fxts_analysis.summary import load_run

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch.py"
DURATION = "0.4"

pytestmark = pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None,
                                reason="network namespaces need root and iproute2")


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def two_hosts() -> Iterator[tuple[tuple[str, str], tuple[str, str]]]:
    """``((netns, address), (netns, address))`` of two "hosts" on one private link."""
    tag = os.getpid() % 100_000
    subnet = f"10.231.{tag % 200 + 20}"
    hosts = ((f"fxtsA{tag}", f"{subnet}.1"), (f"fxtsB{tag}", f"{subnet}.2"))
    veth = (f"fxa{tag}", f"fxb{tag}")
    try:
        for ns, _addr in hosts:
            _ip("netns", "add", ns)
        _ip("link", "add", veth[0], "type", "veth", "peer", "name", veth[1])
        for (ns, addr), dev in zip(hosts, veth, strict=True):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield hosts
    finally:
        for ns, _addr in hosts:
            pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _run(argv: list[str], env: dict[str, str], timeout_s: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in argv], env=env, capture_output=True, text=True, timeout=timeout_s)


def _packets(ns: str) -> int:
    """Packets sent and received so far on the link of ``ns`` (its one veth device)."""
    out = subprocess.run(["ip", "-n", ns, "-s", "-j", "link", "show"], check=True, capture_output=True, text=True)
    return sum(d["stats64"]["rx"]["packets"] + d["stats64"]["tx"]["packets"]
               for d in json.loads(out.stdout) if d["ifname"] != "lo")


def _remote_run(hosts, tmp_path: Path, name: str, *, planner_args: list[str], run_args: list[str]):  # noqa: ANN001, ANN202
    """A run on host A with the planner on host B; returns (summary, bag path, packets that crossed)."""
    (ns_a, addr_a), (ns_b, addr_b) = hosts
    # Any id does (the two network namespaces see no other network); the ROS namespace, this test's
    # own, keeps the launcher's lock on the id from meeting another run's.
    domain_id, ns = 7, f"/two_hosts_{os.getpid()}_{name}"
    env = ros_env(domain_id)
    planner = subprocess.Popen(
        ["ip", "netns", "exec", ns_b, sys.executable, str(LAUNCH), "node", "fxts_planner", "--manual",
         "--domain-id", str(domain_id), "--namespace", ns, "--peer", addr_a, *planner_args],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        before = _packets(ns_a)
        run = _run(["ip", "netns", "exec", ns_a, sys.executable, LAUNCH, "run", "--scenario", "paper1",
                    "--duration", DURATION, "--no-plots", "--quiet", "--out", tmp_path / name,
                    "--domain-id", domain_id, "--namespace", ns, "--remote", "fxts_planner", "--peer", addr_b,
                    *run_args], env=env)
        crossed = _packets(ns_a) - before
        assert run.returncode == 0, run.stdout + run.stderr
        assert planner.poll() is None, "the remote planner exited"  # released, ready for another run
    finally:
        planner.kill()
        planner.communicate(timeout=10)
    summary = json.loads((tmp_path / name / "summary.json").read_text())
    return summary, ns, crossed


def test_the_planner_on_another_host_gives_the_same_lockstep_trajectory(two_hosts, tmp_path) -> None:
    one_host = _run([sys.executable, LAUNCH, "run", "--scenario", "paper1", "--duration", DURATION, "--no-plots",
                     "--quiet", "--out", tmp_path / "one"], env=ros_env(0))
    assert one_host.returncode == 0, one_host.stderr
    summary, ns, crossed = _remote_run(two_hosts, tmp_path, "two", planner_args=[], run_args=[])
    # The old way: the planner reads the whole state stream and keeps one state in 2,000.
    full, _, crossed_full = _remote_run(
        two_hosts, tmp_path, "full", planner_args=["--ros-args", "-r", "segway/boundary_state:=segway/state"],
        run_args=["--set", "segway_sim.expected_readers=[fxts_recorder,fxts_controller,fxts_planner]",
                  "--set", "segway_sim.expected_boundary_readers=[fxts_recorder]"])
    assert summary["composition"] == {"fxts_container": ["fxts_recorder", "segway_sim", "fxts_controller"]}
    assert summary["messages_missing"] == {} and summary["messages_extra"] == {}
    assert f"{ns}/fxts_planner" in summary["nodes_final_diagnostics"]
    a, b = load_run(tmp_path / "one" / "run.mcap"), load_run(tmp_path / "two" / "run.mcap", ns)
    assert a.x.shape == b.x.shape == (4001, 4)
    assert np.array_equal(a.x, b.x)  # bit for bit
    assert np.array_equal(a.u, b.u)
    assert {k: r["z_target"] for k, r in a.references.items()} == {k: r["z_target"] for k, r in b.references.items()}
    assert full["max_dist_ratio"] == summary["max_dist_ratio"]
    # What crossed to the planner: 3 boundary states (t = 0, 0.2, 0.4 s), against the 4,001 states of
    # the whole stream (its reader's history of 100 may drop a few of a burst: it plans on the
    # boundary states only, which the lockstep plant waits on); on the link, the rest is discovery, lifecycle and parameter calls, heartbeats,
    # diagnostics and the plans.
    states_in = int(b.diagnostics[f"{ns}/fxts_planner"]["states_in"])
    c = load_run(tmp_path / "full" / "run.mcap", full["namespace"])
    states_in_full = int(c.diagnostics[f"{full['namespace']}/fxts_planner"]["states_in"])
    print(f"states to the planner: {states_in} ({states_in / float(DURATION):.1f} per simulated second), "
          f"full stream {states_in_full}; packets across the link: {crossed}, full stream {crossed_full}")
    assert states_in == 3 and states_in_full > 3000
    assert crossed < crossed_full
