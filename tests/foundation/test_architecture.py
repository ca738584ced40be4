"""The packages' import directions (docs/architecture.md), checked with import-linter.

The contracts live in ``.importlinter``: the kernels import nothing of the project and no ROS, the
analysis imports no ROS (not even through another module), the bag tools import neither the
controller nor the planner, the mathematics imports no ROS, the ROS plumbing knows no node, and no
module imports one that imports it back. A second check makes sure the tool really reads our
imports: a contract that the code breaks (the launcher importing no analysis) is reported broken.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LINT), "--no-cache", *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_every_import_contract_of_the_architecture_is_kept() -> None:
    cp = _lint()
    assert cp.returncode == 0, cp.stdout + cp.stderr
    assert "0 broken" in cp.stdout and "6 kept" in cp.stdout, cp.stdout


def test_a_contract_the_code_breaks_is_reported(tmp_path: Path) -> None:
    config = tmp_path / "broken.ini"
    config.write_text("[importlinter]\nroot_packages =\n    fxts_bringup\n    fxts_analysis\n\n"
                      "[importlinter:contract:false]\nname = The launcher imports no analysis\ntype = forbidden\n"
                      "source_modules =\n    fxts_bringup.launcher\nforbidden_modules =\n    fxts_analysis\n")
    cp = _lint("--config", str(config))
    assert cp.returncode == 1, cp.stdout + cp.stderr
    assert "BROKEN" in cp.stdout and "fxts_bringup.launcher -> fxts_analysis" in cp.stdout, cp.stdout
