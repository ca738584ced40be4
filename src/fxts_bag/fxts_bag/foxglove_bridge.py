"""The live view: the graph's topics served on localhost over the Foxglove WebSocket protocol.

``launch.py run --foxglove [PORT]`` asks the recorder for it: the recorder hands
:meth:`FoxgloveBridge.offer` every message it records, as the CDR bytes it writes into the bag
(in a container it has them from the in-process bus, serialised once; in a process of its own
from its raw DDS subscriptions), so the live view costs no second receive path in any
composition. Topics are served as foxglove_bridge serves ROS 2 topics: one channel per topic,
message encoding ``cdr``, schema ``pkg/msg/Type`` encoded ``ros2msg`` with the text the recorder
writes into the MCAP schemas (:mod:`fxts_bag.msgdefs`).

The server is foxglove-sdk's (Rust, its own threads). Logging a message on a channel only queues
it for each subscribed client and never waits for one: a client that lags loses the oldest of
its own queue (1,024 messages), and logging costs well under a microsecond with or without
clients (docs/performance.md). What a live view does not need is 10 kHz, and a viewer on the same
two cores would take their time: each topic is forwarded at most ``max_hz`` times per second of
log time (wall clock) on average, in bursts of at most ``BURST``; the rest is skipped for the
viewer only, and the bag keeps every message.

A latched topic (one a node publishes once, or once a period, transient local: the robot's URDF
on ``robot_description``, the latest plan) would reach only the viewers that were subscribed when
it came; as foxglove_bridge hands a new subscriber the publisher's transient-local history, the
bridge keeps the latest message of each latched topic and logs it again when a viewer subscribes
(those already subscribed get it once more).
"""

from __future__ import annotations

import errno
import socket
import threading
from collections.abc import Collection
from typing import Any

from fxts_bag import msgdefs

__all__ = ["DEFAULT_MAX_HZ", "DEFAULT_PORT", "HOST", "BridgeError", "FoxgloveBridge", "check_port", "parse_port",
           "url"]

HOST = "127.0.0.1"
"""Only this machine can connect."""
DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""
CLOSE_WAIT_S = 1.0
"""How long the end of a run waits for the server to close: the SDK's stop waits for each client
to take what is queued for it, about 50 s for one that stopped reading (measured); the process's
exit closes such a connection anyway."""
DEFAULT_MAX_HZ = 100.0
"""Messages per topic and second forwarded to the viewer (a plot of the last 30 s then holds
3,000 points per series)."""
BURST = 16
"""Messages of one topic that may pass at once (more than the graph's nodes publish together)."""


class BridgeError(ValueError):
    """The live view cannot be served as asked (a bad or busy port); one line for the user."""


def url(port: int) -> str:
    """The address to open in the Foxglove app."""
    return f"ws://{HOST}:{port}"


def parse_port(text: str) -> int:
    """The port number ``text`` names: 1..65535, or 0 for a free one the system picks."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        msg = f"--foxglove takes a TCP port 1..65535 (0: a free one), got {text!r}"
        raise BridgeError(msg)
    return port


def check_port(port: int) -> None:
    """Raise :class:`BridgeError` unless the live view could listen on ``HOST:port`` now.

    Before anything starts, so that a busy port is one line, not a failed run; the server binds
    as this probe does (address reuse on, so a port in TIME_WAIT after an earlier run is free).
    """
    parse_port(str(port))
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((HOST, port))
        except OSError as exc:
            reason = "in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
            msg = (f"--foxglove {port}: port {reason} on {HOST} (another live view or Foxglove bridge?): "
                   "give another port, or 0 for a free one")
            raise BridgeError(msg) from None


class _Lane:
    """One topic's channel and its rate limit: a bucket of log time (ns) that each forwarded
    message spends ``1 / max_hz`` of, refilled by the log time that passes, holding at most
    ``BURST`` messages' worth (so messages that come together, such as every node's
    /diagnostics of one second, all pass, while a 10 kHz stream is held to ``max_hz``)."""

    __slots__ = ("credit_ns", "last_ns", "latched", "latest", "log")

    def __init__(self, log: Any, credit_ns: int, *, latched: bool) -> None:
        self.log = log
        self.credit_ns = credit_ns
        self.last_ns = 0
        self.latched = latched
        self.latest: tuple[bytes, int] | None = None
        """A latched topic's newest message and its log time (replaced whole: read by the SDK's thread)."""


class _Listener:
    """The server's callbacks: a viewer that subscribes to a latched topic gets its latest message."""

    def __init__(self, lanes: dict[int, _Lane]) -> None:
        self._lanes = lanes

    def on_subscribe(self, client: Any, channel: Any) -> None:  # noqa: ARG002 - the SDK's signature
        lane = self._lanes.get(channel.id)
        latest = lane.latest if lane is not None else None
        if latest is not None:
            try:
                lane.log(*latest)
            except Exception:  # noqa: BLE001, S110 - the viewer's loss; never the SDK thread's end
                pass


class FoxgloveBridge:
    """A Foxglove WebSocket server on ``HOST:port`` and one channel per topic offered to it."""

    def __init__(self, *, port: int, max_hz: float = DEFAULT_MAX_HZ, name: str = "fxts",
                 latched: Collection[str] = ()) -> None:
        import foxglove  # noqa: PLC0415 - only processes that serve a live view load the SDK

        self._foxglove = foxglove
        self._context = foxglove.Context()  # channels of this server only
        self._latched = frozenset(latched)
        self._by_channel: dict[int, _Lane] = {}
        try:
            self._server = foxglove.start_server(name=name, host=HOST, port=port, context=self._context,
                                                 server_listener=_Listener(self._by_channel))
        except RuntimeError as exc:  # the SDK's FoxgloveError: "Failed to bind port: ..."
            msg = f"live view: cannot serve on {HOST}:{port}: {exc}"
            raise BridgeError(msg) from None
        self._closed = False
        self.port: int = self._server.port
        self.url = url(self.port)
        self._gap_ns = int(1e9 / max_hz) if max_hz > 0 else 0
        self._full_ns = BURST * self._gap_ns
        self._lanes: dict[str, _Lane] = {}
        self.forwarded = 0
        self.errors = 0
        """Messages the SDK refused (the recording never depends on the live view)."""

    def advertise(self, topic: str, type_name: str) -> None:
        """Offer ``topic`` to viewers before its first message (so that they can subscribe in time)."""
        if topic not in self._lanes:
            self._open(topic, type_name)

    def offer(self, topic: str, type_name: str, data: bytes, log_time_ns: int) -> None:
        """Forward one CDR message of ``topic`` unless that would exceed the topic's rate limit
        (``max_hz`` on average over log time, bursts of up to ``BURST``; see :class:`_Lane`)."""
        lane = self._lanes.get(topic)
        if lane is None:
            lane = self._open(topic, type_name)
        if lane.latched:
            lane.latest = (data, log_time_ns)
        credit = lane.credit_ns + log_time_ns - lane.last_ns
        lane.last_ns = log_time_ns
        if credit > self._full_ns:
            credit = self._full_ns
        elif credit < 0:  # log time went back (two receive paths of one topic): no debt
            credit = 0
        if credit < self._gap_ns:
            lane.credit_ns = credit
        else:
            lane.credit_ns = credit - self._gap_ns
            try:
                lane.log(data, log_time_ns)
            except Exception:  # noqa: BLE001 - the viewer's loss; the recorder must go on
                self.errors += 1
            else:
                self.forwarded += 1

    def _open(self, topic: str, type_name: str) -> _Lane:
        fg = self._foxglove
        schema = fg.Schema(name=type_name, encoding="ros2msg", data=msgdefs.schema_text(type_name).encode())
        channel = fg.Channel(topic, schema=schema, message_encoding="cdr", context=self._context)
        # The SDK's own log, without Channel.log's JSON conveniences (about 1 us a message under load).
        lane = self._lanes[topic] = _Lane(channel.base.log, self._full_ns, latched=topic in self._latched)
        self._by_channel[channel.id()] = lane
        return lane

    def close(self) -> None:
        """Stop serving (connected clients see the connection close), waiting at most
        ``CLOSE_WAIT_S`` for it; once."""
        if self._closed:
            return
        self._closed = True
        stopper = threading.Thread(target=self._server.stop, name="fxts-live-view-stop", daemon=True)
        stopper.start()
        stopper.join(CLOSE_WAIT_S)
