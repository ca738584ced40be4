"""The directory of one run: what a run writes there, and whether a new run may use it."""

from __future__ import annotations

import shutil
from pathlib import Path

__all__ = ["RUN_FILES", "prepare_output_dir"]

RUN_FILES = ("run.mcap", "run.mcap.damaged", "summary.json", "summary.json.tmp", "params.yaml", "node_params.yaml",
             "recorder.yaml", "report.md", "fig2.png", "fig3.png", "states.png", "periods.png", ".recorder_status.json", ".recorder_status.json.tmp", "logs")
"""What a run writes into its directory (``--force`` removes exactly these; the two
``.recorder_status.json`` names are what runs of earlier versions left, before the recorder's
status went over ROS)."""


def _earlier_text(out: Path) -> str:
    """``; interrupted at t = 1.2 s`` when the earlier run in ``out`` stopped early."""
    import json  # noqa: PLC0415

    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return ""
    if not isinstance(summary, dict) or not summary.get("aborted"):
        return ""
    at = summary.get("stopped_at_s")
    where = "" if at is None else f" at t = {at:.4g} s"
    return f"; it was interrupted{where}" if summary["aborted"] == "interrupted" else f"; it stopped early{where}"


def prepare_output_dir(out: Path, *, force: bool) -> None:
    """Create ``out`` or check it can take this run; raises ValueError with one line."""
    if out.exists() and not out.is_dir():
        msg = f"--out {out}: exists and is not a directory"
        raise ValueError(msg)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        msg = f"--out {out}: cannot create the directory ({exc.strerror or exc})"
        raise ValueError(msg) from None
    earlier = [name for name in RUN_FILES if (out / name).exists()]
    if earlier and not force:
        msg = (f"--out {out} holds an earlier run ({', '.join(earlier[:3])}{', ...' if len(earlier) > 3 else ''}"
               f"{_earlier_text(out)}): choose another directory, or --force to replace that run's files "
               f"(`launch.py report {out}` remakes its report and figures without running it again)")
        raise ValueError(msg)
    try:
        for name in earlier:
            path = out / name
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
        probe = out / ".fxts-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        msg = f"--out {out}: cannot write there ({exc.strerror or exc})"
        raise ValueError(msg) from None
