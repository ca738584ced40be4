"""A small Foxglove WebSocket client (subprotocol ``foxglove.sdk.v1``), as the Foxglove app talks to a live view.

The server sends ``serverInfo`` and ``advertise`` (JSON text frames); the client sends
``{"op": "subscribe", "subscriptions": [{"id": N, "channelId": C}]}``; each message then comes as a
binary frame: opcode 0x01, subscription id (uint32 LE), log time (uint64 LE, ns), payload.

As a script (the live-view benchmark's viewer): ``foxglove_client.py URL [--wait S]`` connects
(retrying until the server is up), subscribes to every channel as it is advertised, reads until
the server closes, and prints ``{"messages": {topic: count}, "bytes": N}`` as one JSON line;
with ``--stall`` it stops reading once it has subscribed (a viewer that hangs) until ``--timeout``.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from collections.abc import Iterator
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
_DATA_HEAD = struct.Struct("<BIQ")  # opcode, subscription id, log time


class LiveClient:
    """One connection; :attr:`channels` holds what the server advertised, by topic."""

    def __init__(self, url: str, *, wait_s: float = 30.0) -> None:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                self.ws: ClientConnection = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5, close_timeout=1,
                                                    max_size=None, legacy=True)
                break
            except OSError:  # not listening yet
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.server_info: dict[str, Any] = json.loads(self.ws.recv(timeout=10))
        self.channels: dict[str, dict[str, Any]] = {}
        self._topic_of: dict[int, str] = {}  # subscription id -> topic
        self.closed = False

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.ws.close()

    def _text(self, text: str) -> None:
        msg = json.loads(text)
        if msg.get("op") == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["topic"]] = ch

    def subscribe(self, topic: str) -> None:
        sub_id = len(self._topic_of) + 1
        self._topic_of[sub_id] = topic
        self.ws.send(json.dumps({"op": "subscribe",
                                 "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]}))

    def subscribe_new(self) -> None:
        """Subscribe to every advertised topic not subscribed yet."""
        for topic in sorted(self.channels.keys() - set(self._topic_of.values())):
            self.subscribe(topic)

    def events(self, timeout_s: float) -> Iterator[tuple[str, int, bytes] | None]:
        """Messages of the subscribed topics as ``(topic, log_time_ns, payload)``, and None after
        each text frame (so a caller can look at :attr:`channels`), until ``timeout_s`` passes or
        the server closes (then :attr:`closed` is set)."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            except ConnectionClosed:
                self.closed = True
                return
            if isinstance(frame, str):
                self._text(frame)
                yield None
            elif frame[0] == MESSAGE_DATA:
                _op, sub_id, log_time = _DATA_HEAD.unpack_from(frame)
                yield self._topic_of[sub_id], log_time, frame[_DATA_HEAD.size:]


def main() -> int:
    ap = argparse.ArgumentParser(description="Subscribe to every channel of a live view and count what arrives.")
    ap.add_argument("url")
    ap.add_argument("--wait", type=float, default=60.0, help="how long to retry connecting [s]")
    ap.add_argument("--timeout", type=float, default=600.0, help="longest time to read [s]")
    ap.add_argument("--stall", action="store_true", help="stop reading once subscribed")
    args = ap.parse_args()
    counts: dict[str, int] = {}
    size = 0
    with LiveClient(args.url, wait_s=args.wait) as client:
        for event in client.events(args.timeout):
            if event is None:
                client.subscribe_new()
                if args.stall and client.channels:
                    time.sleep(args.timeout)
                    break
                continue
            counts[event[0]] = counts.get(event[0], 0) + 1
            size += len(event[2])
    print(json.dumps({"messages": counts, "bytes": size}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
