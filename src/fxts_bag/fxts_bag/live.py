"""Which ROS domain ``topics``, ``echo`` and ``hz`` look at: the run you mean, found for you.

``launch.py run`` picks a free domain id and leaves a note with the id's lock
(:func:`fxts_ros.domain.live_notes`): its output directory, scenario and start time. The tools
take, in this order: ``--domain-id N``; ``--run DIR``, the live run writing into DIR; the newest
live run on this machine; and when there is none, ``$ROS_DOMAIN_ID`` (or 0). Each says on stderr
which domain it uses and why, so a tool that shows nothing is never a mystery.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from fxts_ros.domain import live_notes

__all__ = ["NoLiveRun", "live_recorder", "resolve_domain", "resolve_run"]


class NoLiveRun(ValueError):
    """``--run DIR`` names no live run (one line for the user)."""


def _env_domain() -> int:
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0"))
    except ValueError:
        return 0


def _describe(note: dict) -> str:
    started = time.strftime("%H:%M:%S", time.localtime(float(note.get("started", 0))))
    ns = note.get("namespace", "/")
    under = f", under {ns}: its topics are {ns}/segway/state, ..." if ns != "/" else ""
    return f"the live run of {note.get('scenario', '?')} writing {note.get('out', '?')} (started {started}{under})"


def resolve_domain(domain_id: int | None, run_dir: Path | None) -> tuple[int, str]:
    """``(domain id, why)``: the domain the tool should join and a sentence saying why."""
    domain, why, _namespace = resolve_run(domain_id, run_dir)
    return domain, why


def resolve_run(domain_id: int | None, run_dir: Path | None) -> tuple[int, str, str]:
    """``(domain id, why, namespace)``: as :func:`resolve_domain`, and the namespace of the run
    found (``/`` when none was, or ``--domain-id`` chose; :func:`live_recorder` tells which)."""
    if domain_id is not None:
        return domain_id, "as given by --domain-id", "/"
    notes = live_notes()
    if run_dir is not None:
        want = run_dir.resolve()
        for d, note in notes:
            if Path(note.get("out", "")) == want:
                return d, _describe(note), str(note.get("namespace", "/"))
        msg = (f"--run {run_dir}: no live run is writing there (its graph is gone once it has finished; "
               "`launch.py replay DIR` republishes a recorded run)")
        raise NoLiveRun(msg)
    if notes:
        newest, note = max(notes, key=lambda item: float(item[1].get("started", 0)))
        others = len(notes) - 1
        more = f"; {others} other live run{'s' if others > 1 else ''}: --run DIR picks one" if others else ""
        return newest, _describe(note) + more, str(note.get("namespace", "/"))
    env = _env_domain()
    source = "$ROS_DOMAIN_ID" if "ROS_DOMAIN_ID" in os.environ else "the default, 0"
    return env, (f"{source}: no live fxts run on this machine (`launch.py run` prints its domain id; "
                 "pass --domain-id N or --run DIR)"), "/"


def live_recorder(domain_id: int, namespace: str) -> str | None:
    """The full name of the recorder of the live fxts run on ``domain_id`` under ``namespace``
    (``/robot1/fxts_recorder``), or None when no such run holds the id: a tool that lists the
    graph waits until discovery has found it (its endpoints can come seconds after another
    participant's on a loaded machine)."""
    for d, note in live_notes():
        if d == domain_id and str(note.get("namespace", "/")) == namespace:
            return f"{namespace.rstrip('/')}/fxts_recorder"
    return None
