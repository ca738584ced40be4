"""The command line as a new user meets it: help pages, and bags given as run directories, files
that are not bags, topics a bag does not have, an interrupted replay, and a closed pipe."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fxts_bringup.processes import ros_env
from fxts_ros.domain import reserve_domain_id

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch.py"
COMMANDS = ("run", "compare", "replay", "topics", "echo", "hz", "param", "node", "report", "repair", "sweep", "study")


def _cli(*args: str | Path, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(LAUNCH), *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, **kw)  # type: ignore[call-overload]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    cp = _cli("run", "--scenario", "paper1", "--out", out, "--duration", "0.2", "--no-plots", "--quiet")
    assert cp.returncode == 0, cp.stderr
    return out


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_page_says_what_it_does_and_every_option_has_help(command: str) -> None:
    cp = _cli(command, "--help")
    assert cp.returncode == 0, cp.stderr
    text = cp.stdout
    body = text.split("\n\n", 2)[1]  # the paragraph after the usage
    assert not body.startswith(("positional arguments", "options")), text
    # Every option line (two-space indent, a dash) carries a description, on it or on the next line.
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if re.match(r"^  -", line) and "  " not in line.strip():
            follow = lines[i + 1] if i + 1 < len(lines) else ""
            assert follow.startswith(" " * 20), f"{command}: no help for {line.strip()}"
    assert "0.03183098861837907" not in text  # defaults read as numbers, not float reprs


def test_replay_and_repair_take_a_run_directory(run_dir: Path) -> None:
    fixed = _cli("repair", run_dir)
    assert fixed.returncode == 0, fixed.stderr
    assert f"{run_dir / 'run.mcap'} is already a finalised MCAP" in fixed.stdout
    with reserve_domain_id() as domain:
        rep = _cli("replay", run_dir, "--rate", "0", "--topics", "/clock", "--domain-id", str(domain),
                   env=ros_env(domain))
    assert rep.returncode == 0, rep.stderr
    assert "[replay] done: 2001 messages" in rep.stdout


def test_a_file_that_is_no_bag_and_a_topic_it_does_not_have_are_one_line_each(run_dir: Path) -> None:
    with reserve_domain_id() as domain:
        env = ros_env(domain)
        not_bag = _cli("replay", ROOT / "README.md", "--domain-id", str(domain), env=env)
        missing = _cli("replay", run_dir, "--topics", "/nope", "/clock", "--domain-id", str(domain), env=env)
    assert not_bag.returncode == 2 and "Traceback" not in not_bag.stderr, not_bag.stderr
    assert not_bag.stderr == f"launch.py replay: {ROOT / 'README.md'} is not an MCAP file (it is text)\n"
    assert missing.returncode == 2 and "not in" in missing.stderr and "/nope" in missing.stderr, missing.stderr
    assert "/clock" not in missing.stderr.split("(it has")[0]  # only the absent one is named


def test_a_replay_into_a_live_runs_domain_is_refused(run_dir: Path, tmp_path: Path) -> None:
    # Its messages went into the live run's bag and summary (every topic "extra", a real-time
    # factor of 121) without a word. A live run is a holder of the id that left its note.
    note = {"scenario": "paper1", "out": str(tmp_path / "live"), "namespace": "/", "started": time.time()}
    with reserve_domain_id(note=note) as domain:
        cp = _cli("replay", run_dir, "--rate", "0", "--domain-id", str(domain), env=ros_env(domain))
    assert cp.returncode == 2, cp.stderr
    assert cp.stderr == (f"launch.py replay: ROS domain id {domain} is in use by a live fxts run (the run of paper1 "
                         f"writing {tmp_path / 'live'}): replaying into it would mix this bag's messages into that "
                         "run's recording; give another --domain-id\n")


def test_an_interrupted_replay_says_so(run_dir: Path) -> None:
    with reserve_domain_id() as domain:
        # Paced by log time at 1/100 of the recording's speed: it would take minutes.
        proc = subprocess.Popen([sys.executable, str(LAUNCH), "replay", run_dir, "--rate", "0.01",
                                 "--domain-id", str(domain)], cwd=ROOT, env=ros_env(domain),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            first = proc.stdout.readline()  # type: ignore[union-attr]
            assert first.startswith("[replay]"), first
            while time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.5)
                break
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 130, err
    assert "[replay] interrupted:" in out and "[replay] done" not in out, out


def test_output_into_a_closed_pipe_ends_quietly(run_dir: Path) -> None:
    proc = subprocess.Popen([sys.executable, str(LAUNCH), "repair", run_dir / "run.mcap", "--out",
                             run_dir.parent / "copy.mcap"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # type: ignore[union-attr]  # the reader is gone, as with '| head -0'
    err = proc.stderr.read().decode()  # type: ignore[union-attr]
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_one_mistake_one_exit_code_and_a_truncated_bag_points_at_repair(run_dir: Path, tmp_path: Path) -> None:
    trunc = tmp_path / "trunc.mcap"
    data = (run_dir / "run.mcap").read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    with reserve_domain_id() as domain:
        env = ros_env(domain)
        replayed = _cli("replay", trunc, "--domain-id", str(domain), env=env)
        not_bag = [_cli(cmd, ROOT / "README.md", env=env) for cmd in ("replay", "repair")]
    assert replayed.returncode == 2, replayed.stderr
    assert replayed.stderr == (f"launch.py replay: {trunc} is truncated or was not finalised: run "
                               f"`launch.py repair {trunc}`\n")
    # A file that is no MCAP is invalid input to both, with the same words.
    assert [cp.returncode for cp in not_bag] == [2, 2], [cp.stderr for cp in not_bag]
    for cmd, cp in zip(("replay", "repair"), not_bag, strict=True):
        assert cp.stderr == f"launch.py {cmd}: {ROOT / 'README.md'} is not an MCAP file (it is text)\n"
    fixed = _cli("repair", trunc)  # and repair does make it whole
    assert fixed.returncode == 0, fixed.stderr


def test_ctrl_c_while_the_libraries_load_is_one_line(tmp_path: Path) -> None:
    # It printed some 40 lines of the import under way (scipy's, say) ending in KeyboardInterrupt.
    p = subprocess.Popen([sys.executable, str(LAUNCH), "run", "--scenario", "paper1", "--out", str(tmp_path / "r"),
                          "--duration", "1"],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)  # launch.py is still importing (about 1 s before its first line)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    if out:  # the machine was fast enough to start the run: its own interruption handling answered
        pytest.skip("the run had started before the signal")
    assert p.returncode == 130 and err == "launch.py: interrupted before anything started\n", err


@pytest.mark.parametrize(("args", "line"), [
    (["topics", "list", "--wait", "-1"], "launch.py topics: --wait must be a positive, finite number of seconds, got -1"),
    (["echo", "/x", "--count", "-1"], "launch.py echo: --count must be a whole number >= 0 (0: never stop), got -1"),
    (["hz", "/x", "--window", "0"], "launch.py hz: --window must be a positive, finite number of seconds, got 0"),
    (["hz", "/x", "--window", "nan"], "launch.py hz: --window must be a positive, finite number of seconds, got nan"),
    (["replay", "README.md", "--rate", "nan"],
     "launch.py replay: --rate must be a finite number >= 0 (0: no waiting), got nan"),
])
def test_an_inspection_number_out_of_range_is_one_line_with_exit_2(args: list[str], line: str) -> None:
    # They were taken as given (a wait of -1 s, a rate of nan).
    cp = _cli(*args)
    assert cp.returncode == 2 and cp.stderr == line + "\n", cp.stderr
