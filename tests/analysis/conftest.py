"""Paths of the analysis tests (the summary, the verdict, the plots and reports, the progress)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
LAUNCH = ROOT / "launch.py"
HERE = Path(__file__).resolve().parent
