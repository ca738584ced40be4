"""Pick a free ROS domain id for one run, and the environment that isolates it on localhost.

A run holds an exclusive ``flock`` on ``$TMPDIR/fxts-ros-domain-<id>.lock`` for as long as it
uses the id, so parallel launcher runs and tests on one machine never share a domain. The DDS
discovery port of the id must also be bindable, which skips ids
that other ROS software on the machine is already using (we probe 7410 + 250 id, the unicast
discovery port of participant 0; a probe, not a guarantee: the lock file is what isolates our runs).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

# Domain ids whose RTPS ports stay below the Linux ephemeral range (ROS 2 guidance: 0-101).
DOMAIN_IDS = range(1, 102)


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


def isolated_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of a process on ``domain_id`` with discovery limited to this machine."""
    return discovery_env(domain_id, base)


def _port_free(domain_id: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", 7410 + 250 * domain_id))  # unicast discovery port of participant 0
        except OSError:
            return False
    return True


@contextlib.contextmanager
def reserve_domain_id(preferred: int | None = None, *, namespace: str = "/") -> Iterator[int]:
    """Hold a domain id for the duration of the ``with`` block.

    ``preferred`` is used when given (and locked, so two runs asking for it are told at once);
    otherwise the first free id of :data:`DOMAIN_IDS` is taken. A run under a ``namespace`` other
    than the root shares ``preferred`` with runs under other namespaces (its nodes and topics are
    its own), not with another run under the same namespace.
    """
    lock_dir = Path(tempfile.gettempdir())
    candidates = [preferred] if preferred is not None else list(DOMAIN_IDS)
    tag = "" if preferred is None or namespace == "/" else namespace.replace("/", "_")
    for domain_id in candidates:
        if not 0 <= domain_id <= 232:
            msg = f"ROS domain id must be in 0..232, got {domain_id}"
            raise ValueError(msg)
        fd = os.open(lock_dir / f"fxts-ros-domain-{domain_id}{tag}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        if preferred is None and not _port_free(domain_id):
            os.close(fd)
            continue
        try:
            yield domain_id
        finally:
            os.close(fd)
        return
    if preferred is not None:
        under = "" if namespace == "/" else f" under {namespace}"
        msg = f"ROS domain id {preferred} is in use by another fxts run{under} on this machine"
        raise RuntimeError(msg)
    msg = "no free ROS domain id in 1..101 on this machine"
    raise RuntimeError(msg)
