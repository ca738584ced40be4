"""``launch.py sweep``: the single-process sweep behind the launcher's command line (tiny run)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _launch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=False)


def test_sweep_subcommand_runs_and_reports_progress(tmp_path: Path) -> None:
    cp = _launch("sweep", "--n", "2", "--modes", "fxt", "--duration", "0.4", "--workers", "1", "--out", str(tmp_path))
    assert cp.returncode == 0, cp.stderr
    assert "[sweep] 2/2 runs" in cp.stderr
    assert "[sweep] fxt: periodically safe" in cp.stdout
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert doc["n"] == 2 and len(doc["runs"]) == 2 and doc["periods"] == 2
    assert (tmp_path / "sweep.png").is_file()


def test_sweep_subcommand_help_and_errors() -> None:
    cp = _launch("sweep", "--help")
    assert cp.returncode == 0 and "usage: launch.py sweep" in cp.stdout
    cp = _launch("sweep", "--scenario", "no_such_scenario", "--n", "1")
    assert cp.returncode == 2 and "no_such_scenario" in cp.stderr
    cp = _launch("sweep", "--n", "0")
    assert cp.returncode == 2
    cp = _launch("run", "--scenario", "paper1", "--out", "x", "--no-such-option")
    assert cp.returncode == 2 and "unrecognized arguments: --no-such-option" in cp.stderr
