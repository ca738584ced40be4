"""Pick a free ROS domain id for one run, and the environment that isolates it on localhost.

A run holds an exclusive ``flock`` on ``$TMPDIR/fxts-ros-domain-<id>.lock`` for as long as it
uses the id, so parallel launcher runs and tests on one machine never share a domain. The DDS
discovery port of the id must also be bindable, which skips ids
that other ROS software on the machine is already using (we probe 7410 + 250 id, the unicast
discovery port of participant 0; a probe, not a guarantee: the lock file is what isolates our runs).

The lock file is also the registry of live runs: a holder may write a note into it (``launch.py
run`` writes its output directory, scenario and start time), which it empties on release; the
inspection tools find a live run by its note (:func:`live_notes`), and an id is live exactly while
its lock is held, so a run killed with SIGKILL leaves a note nobody reads.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

# Domain ids whose RTPS ports stay below the Linux ephemeral range (ROS 2 guidance: 0-101).
DOMAIN_IDS = range(1, 102)
EPHEMERAL_PORT_IDS = range(102, 215)
"""Ids whose RTPS ports (7400 + 250 id + ...) fall in Linux's ephemeral range (32768-60999): usable,
but another program's outgoing connection can hold one of their ports."""


class DomainInUse(RuntimeError):
    """The domain id asked for is held by another run (the user's choice: invalid input)."""


def check_domain_id(domain_id: int, option: str = "--domain-id") -> int:
    """``domain_id`` if DDS can use it (0..232); else ValueError naming ``option``, in one line."""
    if not 0 <= domain_id <= 232:
        msg = f"{option} must be in 0..232, got {domain_id}"
        raise ValueError(msg)
    return domain_id


DISCOVERY = ("localhost", "subnet")
"""``ROS_AUTOMATIC_DISCOVERY_RANGE`` choices: this machine (the default of every run) or the local
subnet (multicast). Static peers are reached from either: two hosts that name each other as
peers find each other with ``localhost``, and nothing else on their network does."""


def discovery_env(domain_id: int, base: dict[str, str] | None = None, *, discovery: str = "localhost",
                  peers: Sequence[str] = ()) -> dict[str, str]:
    """Environment of a process on ``domain_id`` discovering ``discovery``-wide, and also the
    hosts ``peers`` (``ROS_STATIC_PEERS``: addresses or names of machines of the same graph).

    Raises ValueError for an unknown ``discovery`` or a malformed peer.
    """
    if discovery not in DISCOVERY:
        msg = f"--discovery must be one of {', '.join(DISCOVERY)}, got {discovery!r}"
        raise ValueError(msg)
    bad = [p for p in peers if not p or any(c in p for c in "; \t")]
    if bad:
        msg = f"--peer takes a host name or address, got {bad[0]!r}"
        raise ValueError(msg)
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery.upper()
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; conflicts with the range above
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(peers)
    else:
        env.pop("ROS_STATIC_PEERS", None)
    return env


_DISCOVERY_KEYS = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY", "ROS_DOMAIN_ID")


@contextlib.contextmanager
def discovery_of(env: dict[str, str]) -> Iterator[None]:
    """This process's environment with the discovery settings of ``env``, for one ``rclpy.init``
    (rcl reads them from the environment at init); restored afterwards."""
    saved = {k: os.environ.get(k) for k in _DISCOVERY_KEYS}
    try:
        for k in _DISCOVERY_KEYS:
            if k in env:
                os.environ[k] = env[k]
            else:
                os.environ.pop(k, None)
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _port_free(domain_id: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", 7410 + 250 * domain_id))  # unicast discovery port of participant 0
        except OSError:
            return False
    return True


_LOCK_PREFIX = "fxts-ros-domain-"


def _lock_path(domain_id: int, namespace: str = "/") -> Path:
    """The lock of ``domain_id`` (the root namespace's, shared by the namespaced runs), or the
    lock of one namespace on it (``fxts-ros-domain-7@robot1%2Farm.lock`` for ``/robot1/arm``)."""
    tag = "" if namespace == "/" else "@" + namespace.strip("/").replace("%", "%25").replace("/", "%2F")
    return Path(tempfile.gettempdir()) / f"{_LOCK_PREFIX}{domain_id}{tag}.lock"


def _lock(path: Path, kind: int) -> int | None:
    """An open descriptor of ``path`` locked with ``kind``, or None when someone else holds it."""
    fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, kind | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


@contextlib.contextmanager
def reserve_domain_id(preferred: int | None = None, *, note: dict[str, Any] | None = None,
                      namespace: str = "/") -> Iterator[int]:
    """Hold a domain id for the duration of the ``with`` block.

    ``preferred`` is used when given (and locked, so two runs asking for it are told at once);
    otherwise the first free id of :data:`DOMAIN_IDS` is taken. ``note`` (JSON) is what
    :func:`live_notes` tells about this holder while it holds the id.

    Runs under namespaces other than the root may share ``preferred`` (their nodes and topics are
    their own): each holds the id's lock shared and its namespace's lock exclusively. A run in the
    root namespace records every topic of its domain, so it holds the id's lock exclusively: it
    never shares the id, and no namespaced run joins it.
    """
    candidates = [preferred] if preferred is not None else list(DOMAIN_IDS)
    shared = preferred is not None and namespace != "/"
    for domain_id in candidates:
        check_domain_id(domain_id, "ROS domain id")
        base = _lock(_lock_path(domain_id), fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        if base is None:
            continue
        own = _lock(_lock_path(domain_id, namespace), fcntl.LOCK_EX) if shared else base
        if own is not None and shared and (nested := _nested_holder(domain_id, namespace)):
            os.close(own)
            os.close(base)
            msg = (f"ROS domain id {domain_id} is in use by an fxts run under {nested}{_holders_text(domain_id, nested)}, "
                   f"which nests with {namespace}: runs sharing an id need namespaces that do not contain one another")
            raise DomainInUse(msg)
        if own is None or (preferred is None and not _port_free(domain_id)):
            os.close(base)
            continue
        try:
            # A holder killed without a word leaves its note behind: cleared, or the next holder
            # (a test's reservation, with no note of its own) would pass for that dead run.
            os.ftruncate(own, 0)
            if note is not None:
                os.pwrite(own, json.dumps(note).encode(), 0)
            yield domain_id
        finally:
            if note is not None:
                os.ftruncate(own, 0)
            if own != base:
                os.close(own)
            os.close(base)
        return
    if preferred is not None:
        raise DomainInUse(in_use_text(preferred, namespace))
    msg = "no free ROS domain id in 1..101 on this machine"
    raise RuntimeError(msg)


def _holders_text(domain_id: int, namespace: str | None = None) -> str:
    """`` (the run of paper1 writing /abs/runs/s1)`` for the live runs on ``domain_id`` (under
    ``namespace`` only, when given) that left a note; empty when none did."""
    runs = [note for d, note in live_notes() if d == domain_id
            and (namespace is None or note.get("namespace", "/") == namespace)]
    if not runs:
        return ""
    said = [f"the run of {n.get('scenario', '?')} writing {n.get('out', '?')}"
            + ("" if n.get("namespace", "/") == "/" else f" under {n['namespace']}") for n in runs]
    return f" ({'; '.join(said)})"


def live_runs_text(domain_id: int) -> str | None:
    """``the run of paper1 writing /abs/runs/s1`` (``; ``-joined) for the live fxts runs on
    ``domain_id``, None when none holds it (a tool that would disturb a run asks first)."""
    text = _holders_text(domain_id)
    return text[2:-1] if text else None


def in_use_text(domain_id: int, namespace: str = "/") -> str:
    """Why ``--domain-id domain_id`` cannot be had now, naming the runs that hold it and the way out."""
    holders = _holders_text(domain_id) or " (it left no note: a test's or another tool's reservation)"
    if namespace == "/":
        way = ("leave --domain-id out for a free one, or give each run sharing an id its own --namespace "
               "(runs under different namespaces may share one)")
    else:
        way = (f"leave --domain-id out for a free one; runs under different namespaces may share an id, "
               f"but not with a run in the root namespace or another run under {namespace}")
    return f"ROS domain id {domain_id} is in use by another fxts run on this machine{holders}: {way}"


def _held(path: Path) -> bool:
    fd = _lock(path, fcntl.LOCK_EX)
    if fd is None:
        return True
    os.close(fd)
    return False


def _nested_holder(domain_id: int, namespace: str) -> str | None:
    """The namespace of a live run on ``domain_id`` that contains ``namespace`` or lies inside it."""
    mine = namespace.rstrip("/") + "/"
    for path in Path(tempfile.gettempdir()).glob(f"{_LOCK_PREFIX}{domain_id}@*.lock"):
        other = "/" + path.stem.split("@", 1)[1].replace("%2F", "/").replace("%25", "%")
        theirs = other + "/"
        if other != namespace.rstrip("/") and (theirs.startswith(mine) or mine.startswith(theirs)) and _held(path):
            return other
    return None


def live_notes() -> list[tuple[int, dict[str, Any]]]:
    """``[(domain id, note)]`` of every holder that left a note and holds its lock now (see the
    module); runs under namespaces that share an id each have their own."""
    out: list[tuple[int, dict[str, Any]]] = []
    for path in Path(tempfile.gettempdir()).glob(f"{_LOCK_PREFIX}*.lock"):
        try:
            domain_id = int(path.stem[len(_LOCK_PREFIX):].split("@", 1)[0])
            text = path.read_text()
        except (OSError, ValueError):
            continue
        if not text.strip():
            continue  # free, or held without a note (a test's reservation)
        fd = _lock(path, fcntl.LOCK_EX)
        if fd is not None:  # nobody holds it: a note left by a killed holder
            os.close(fd)
            continue
        try:
            note = json.loads(text)
        except ValueError:
            continue
        if isinstance(note, dict):
            out.append((domain_id, note))
    return out
