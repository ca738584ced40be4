"""What the live view (``launch.py run --foxglove``) costs: per message, and the loop side by side.

Per message: :meth:`FoxgloveBridge.offer` of a SegwayState (CDR, 10 kHz log times) in this process,
with no client, with a client that reads everything (the test suite's Foxglove WebSocket client,
``tests/launcher/foxglove_client.py``, in a process of its own, as the Foxglove app would be),
and with one that subscribed and then stopped reading; each with the default rate limit (100 per
topic and second) and with none (every message handed to the SDK). Medians of 5 repeats.

The loop: lockstep (5 s simulated) and realtime at 10 kHz (5 s) composed through the launcher,
without ``--foxglove``, with it and no client, with a client at the default rate and with a client
taking every message (``--foxglove-rate 0``), interleaved repeat by repeat (:mod:`bench.bench_graph`
measures each run), medians.
"""

from __future__ import annotations

import contextlib
import json
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from bench import bench_graph

__all__ = ["graph", "per_message", "run"]

ROOT = Path(__file__).resolve().parent.parent
CLIENT = ROOT / "tests" / "launcher" / "foxglove_client.py"
N = 200_000  # 20 s of one 10 kHz topic
LOOP_VARIANTS = {
    "without": (),
    "foxglove, no client": ("--foxglove", "{port}"),
    "foxglove + client": ("--foxglove", "{port}", "client"),
    "foxglove + client, every message": ("--foxglove", "{port}", "--foxglove-rate", "0", "client"),
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _client(url: str, *, stall: bool = False) -> Iterator[dict]:
    """A viewer process subscribed to every channel of ``url``; the dict it yields gets the
    viewer's counts once the server has closed (a stalled viewer is killed and counts nothing)."""
    proc = subprocess.Popen([sys.executable, str(CLIENT), url, "--wait", "120", *(["--stall"] if stall else [])],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    result: dict = {}
    try:
        yield result
        if stall:
            return
        out, err = proc.communicate(timeout=60)
        if proc.returncode != 0:
            msg = f"the Foxglove client failed ({proc.returncode}): {err[-1500:]}"
            raise RuntimeError(msg)
        result.update(json.loads(out.strip().splitlines()[-1]))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _offer_us(bridge, data: bytes) -> float:
    """Median µs per offer over 5 runs of ``N`` messages 100 µs of log time apart."""
    times = []
    t_ns = 10**18
    for _ in range(5):
        t0 = time.perf_counter()
        for _k in range(N):
            t_ns += 100_000
            bridge.offer("/segway/state", "fxts_msgs/msg/SegwayState", data, t_ns)
        times.append((time.perf_counter() - t0) / N * 1e6)
    return statistics.median(times)


def per_message() -> dict:
    from fxts_msgs.msg import SegwayState  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from fxts_bag.foxglove_bridge import FoxgloveBridge  # noqa: PLC0415
    from fxts_ros.cdr import serializer  # noqa: PLC0415

    data = serializer(SegwayState)(SegwayState(header=Header(frame_id="map"), step=1, p=0.5))
    res: dict = {"bytes": len(data), "messages": N}
    for max_hz, key in ((100.0, "rate_100"), (0.0, "every_message")):
        row = res[key] = {}
        for viewer in ("no client", "client reading", "client stalled"):
            bridge = FoxgloveBridge(port=0, max_hz=max_hz)
            try:
                bridge.offer("/segway/state", "fxts_msgs/msg/SegwayState", data, 0)  # advertise the channel
                with contextlib.ExitStack() as stack:
                    counts = {}
                    if viewer != "no client":
                        counts = stack.enter_context(_client(bridge.url, stall=viewer == "client stalled"))
                        stack.callback(bridge.close)  # a reading client stops when the server does
                        time.sleep(2.0)  # subscribed by then (the protocol does not acknowledge it)
                    row[viewer] = {"us_per_offer": _offer_us(bridge, data), "forwarded": bridge.forwarded}
                if counts:
                    row[viewer]["client_received"] = sum(counts["messages"].values())
            finally:
                bridge.close()
    return res


def _variant(options: tuple[str, ...], measure: Callable[[tuple[str, ...]], dict]) -> dict:
    port = _free_port()
    args = tuple(a.format(port=port) for a in options if a != "client")
    if "client" not in options:
        return measure(args)
    with _client(f"ws://127.0.0.1:{port}") as counts:
        result = measure(args)
    result["client_received"] = sum(counts["messages"].values())
    return result


def graph(*, repeats: int = 3) -> dict:
    """Lockstep and realtime composed, each variant of ``LOOP_VARIANTS``, interleaved; medians."""
    measures: dict[str, tuple[str, Callable[[tuple[str, ...]], dict]]] = {
        "lockstep": ("exchanges_per_s", lambda o: bench_graph.lockstep_run(o, bench_graph.COMPOSED_S)),
        "realtime": ("plant_states_per_s", lambda o: bench_graph.realtime(options=o)),
    }
    runs: dict[str, dict[str, list[dict]]] = {m: {v: [] for v in LOOP_VARIANTS} for m in measures}
    for _ in range(repeats):
        for mode, (_key, measure) in measures.items():
            for name, options in LOOP_VARIANTS.items():
                runs[mode][name].append(_variant(options, measure))
    out: dict = {"runs": runs}
    for mode, (key, _measure) in measures.items():
        med = {name: statistics.median(r[key] for r in rs) for name, rs in runs[mode].items()}
        out[mode] = {name: {key: m, "over_without": m / med["without"]} for name, m in med.items()}
        if mode == "realtime":
            for name, rs in runs[mode].items():
                out[mode][name]["deadline_misses"] = [r["deadline_misses"] for r in rs]
                out[mode][name]["latency_p99_us"] = statistics.median(r["latency_p99_us"] for r in rs)
        for name, rs in runs[mode].items():
            out[mode][name]["all_recorded"] = all(r["all_recorded"] for r in rs)
            if "client_received" in rs[0]:
                out[mode][name]["client_received"] = [r["client_received"] for r in rs]
    return out


def run() -> dict:
    return {"per_message": per_message(), "graph": graph()}


if __name__ == "__main__":
    # python -m bench.bench_live [per_message | graph [REPEATS]]: one part alone, as JSON
    which = sys.argv[1:2] or ["all"]
    parts = {"per_message": per_message, "graph": lambda: graph(repeats=int((sys.argv[2:3] or ["3"])[0]))}
    print(json.dumps({k: f() for k, f in parts.items() if which[0] in (k, "all")}, indent=2))
