"""A run that is interrupted is reported for what it did, as partial, never with a verdict as if it had
finished; ``launch.py report DIR`` makes the figures and report of a run directory again; a rerun
into that directory points at it."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import LAUNCH, PY, ROOT

FIGURES = ("fig2.png", "fig3.png", "states.png", "periods.png")


def _cli(*args: str | Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PY, LAUNCH, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("partial") / "run"
    # Its progress (a line a second into a pipe) says when the plant has run a period or so.
    proc = subprocess.Popen([PY, LAUNCH, "run", "--scenario", "paper1", "--out", out, "--duration", "20"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    head = []
    try:
        deadline = time.monotonic() + 120
        for line in proc.stdout:  # type: ignore[union-attr]
            head.append(line)
            m = re.search(r"t = ([\d.]+) / 20 s sim", line)
            if (m and float(m.group(1)) > 0.3) or time.monotonic() > deadline:
                break
        assert proc.poll() is None, "".join(head)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=240)
        stdout = "".join(head) + stdout
    finally:
        if proc.poll() is None:
            proc.kill()
    return out, subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def test_an_interrupted_run_is_reported_as_partial_with_its_figures(interrupted) -> None:
    out, cp = interrupted
    assert cp.returncode == 130, cp.stdout + cp.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["aborted"] == "interrupted" and s["partial"] is True and s["duration_s"] == 20.0
    assert s["periodic_safety"] is None and isinstance(s["periodic_safety_so_far"], bool)
    at = s["stopped_at_s"]
    assert at == s["sim_time_s"] and 0.3 <= at < 20
    where = f"interrupted at t = {at:.4g} s of 20 s simulated"
    # The verdict printed and the report's say where it stopped, and give none.
    verdict = next(line for line in cp.stdout.splitlines() if "verdict:" in line)
    assert f"verdict: none (partial run: {where}; {s['periods_completed']} of 100 periods completed)" in verdict
    assert "periodically safe" not in verdict
    report = (out / "report.md").read_text()
    assert report.splitlines()[0].endswith(", partial")
    assert f"**Partial run: {where}; " in report and "**Verdict: no verdict (partial run)**" in report
    # The loop's own speed, over the steps it made before it was stopped.
    assert s["loop_real_time_factor"] > 0 and s["exchanges_per_s"] > 0
    assert s["loop_real_time_factor"] == pytest.approx(s["exchanges_per_s"] * 1e-4)
    assert f"- real-time factor of the loop: {s['loop_real_time_factor']:.3g}" in report
    for f in FIGURES:
        assert (out / f).stat().st_size > 10_000, f
    assert cp.stderr.strip().splitlines()[-1] == (
        f"launch.py: run {where} (SIGINT/SIGTERM); what {out} holds covers the partial run")


def test_report_remakes_the_figures_and_report_and_a_rerun_points_at_it(interrupted) -> None:
    out, _cp = interrupted
    before = json.loads((out / "summary.json").read_text())
    for f in ("report.md", *FIGURES):
        (out / f).unlink()
    cp = _cli("report", out)
    assert cp.returncode == 0, cp.stderr
    assert all((out / f).is_file() for f in ("report.md", *FIGURES))
    assert "**Partial run: interrupted at t = " in (out / "report.md").read_text()
    assert json.loads((out / "summary.json").read_text()) == before  # the run's own summary is kept
    again = _cli("run", "--scenario", "paper1", "--out", out, "--duration", "0.2")
    assert again.returncode == 2, again.stderr
    assert f"it was interrupted at t = {before['stopped_at_s']:.4g} s" in again.stderr
    assert f"`launch.py report {out}` remakes its report and figures" in again.stderr


def test_report_refuses_what_is_no_run_directory_in_one_line(tmp_path: Path) -> None:
    cp = _cli("report", tmp_path)
    assert (cp.returncode, cp.stderr) == (2, f"launch.py report: {tmp_path} is not a run directory: it has no "
                                             "run.mcap\n")
    (tmp_path / "run.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(64))  # cut: never finalised
    (tmp_path / "params.yaml").write_text("segway_sim: {ros__parameters: {}}\n")
    cp = _cli("report", tmp_path)
    assert cp.returncode == 2 and re.search(r"is truncated or was not finalised: run `launch.py repair .*` first",
                                            cp.stderr), cp.stderr


def test_a_runs_params_yaml_keeps_its_duration(tmp_path: Path) -> None:
    from fxts_analysis import scenarios

    sc = scenarios.load("paper1", duration_s=0.4)
    f = tmp_path / "params.yaml"
    f.write_text(sc.params_yaml())
    assert scenarios.load(str(f)).duration_s == 0.4  # not the 5 s default


def test_the_verdict_words_of_a_partial_summary() -> None:
    from fxts_analysis.report import partial_text, verdict_text

    assert verdict_text(None) == "no verdict (partial run)"
    assert verdict_text(True) == "periodically safe" and verdict_text(False) == "NOT periodically safe"
    s = {"partial": True, "aborted": "interrupted", "stopped_at_s": 1.25, "duration_s": 5.0, "periods_completed": 6,
         "parameters": {"period_s": 0.2}}
    assert partial_text(s) == "interrupted at t = 1.25 s of 5 s simulated; 6 of 25 periods completed"
    s["aborted"] = "fxts_container exited with code 1"
    assert partial_text(s).startswith("stopped at t = 1.25 s of 5 s simulated (fxts_container exited with code 1)")
    assert partial_text({"partial": False}) is None
