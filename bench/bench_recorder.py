"""The recorder: its bag writers per message, side by side, and its throughput as a process.

``writers()``: the per-message cost of the pure-Python ``mcap`` writer the recorder used before
and of foxglove-sdk's MCAP writer it uses now (compression on the loop's thread, and in one zstd
thread beside it), on the graph's own message mix: per lockstep step a SegwayState, a /clock, a
VoltageCommand and a ControllerStatus, serialised by ``fxts_ros.cdr`` as the nodes' outlets do,
100 us of log time apart, each writer called as the recorder calls it. The variants run
interleaved, round by round, so the machine's noise falls on all of them alike; medians are
reported. Per variant: wall time per message (writer calls and the final close), the loop
thread's CPU time per message (what compression on another thread takes off it), the CPU time of
the whole process, and the longest step (four messages: a chunk that completes lands in one).

``throughput()``: a publisher process sends ``count`` SegwayState messages (pre-serialised CDR,
the graph's stream QoS) as fast as it can into an ``fxts_recorder`` process; the rate is the
recorded count over the span of the recorder's receive timestamps (MCAP log times), so start-up
and discovery do not count.

Run: ``.venv/bin/python -m bench.bench_recorder`` (prints JSON).
"""

from __future__ import annotations

import argparse
import json
from array import array
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from fxts_bringup.processes import executable, ros_env
from fxts_ros.domain import reserve_domain_id

__all__ = ["run", "throughput", "writers"]

TOPICS = (("/segway/state", "fxts_msgs/msg/SegwayState"), ("/clock", "rosgraph_msgs/msg/Clock"),
          ("/segway/voltage", "fxts_msgs/msg/VoltageCommand"),
          ("/fxts/controller_status", "fxts_msgs/msg/ControllerStatus"))
LAUNCHER_CHUNK = 256 << 10
"""The chunk size ``launch.py run`` gives the recorder (fxts_bringup.launcher)."""


def _mix(steps: int) -> list[tuple[int, list[bytes]]]:
    """``[(log time, [state, clock, command, status CDR])]`` of ``steps`` lockstep steps, with
    values that vary as a run's do (the compression ratio depends on them)."""
    import math  # noqa: PLC0415

    from builtin_interfaces.msg import Time  # noqa: PLC0415
    from fxts_msgs.msg import ControllerStatus, SegwayState, VoltageCommand  # noqa: PLC0415
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from fxts_ros.cdr import serializer  # noqa: PLC0415

    ser = {cls: serializer(cls) for cls in (SegwayState, Clock, VoltageCommand, ControllerStatus)}
    out = []
    for k in range(steps):
        t = k * 100_000
        stamp = Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        x = 0.01 * k
        p, v, th, om, u = math.sin(x), math.cos(x), 0.1 * math.sin(3 * x), 0.3 * math.cos(3 * x), 2.0 * math.sin(x)
        state = SegwayState(header=Header(stamp=stamp, frame_id="base_link"), step=k, p=p, v=v, theta=th, omega=om,
                            u_applied=u, lockstep=True)
        clock = Clock(clock=stamp)
        command = VoltageCommand(header=Header(stamp=stamp, frame_id="base_link"), step=k, u=u, u_l=0.5 * u,
                                 u_m=0.5 * u)
        status = ControllerStatus(header=Header(stamp=stamp, frame_id="base_link"), step=k, period=k // 2000,
                                  mode=0, h=0.5 - p * p, dist_to_target=abs(p), slack=0.0, u_l=0.5 * u, u_m=0.5 * u,
                                  u=u, qp_status=0, solve_time_s=3e-6 + 1e-7 * (k % 17))
        out.append((t, [ser[SegwayState](state), ser[Clock](clock), ser[VoltageCommand](command),
                        ser[ControllerStatus](status)]))
    return out


def _old_writer(path: Path, chunk: int) -> tuple[Any, Any]:
    """The recorder's former writer (pure Python), as it was called: one ``add_message`` each.
    Returns ``(step(t, k, state, clock, command, status), close())``."""
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415

    from fxts_bag import msgdefs  # noqa: PLC0415

    f = open(path, "wb")  # noqa: SIM115 - closed by the returned close()
    w = Writer(f, chunk_size=chunk, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="bench")
    add = w.add_message
    ids = []
    for topic, type_name in TOPICS:
        sid = w.register_schema(type_name, "ros2msg", msgdefs.schema_text(type_name).encode())
        ids.append(w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid,
                                      metadata={"offered_qos_profiles": ""}))
    c0, c1, c2, c3 = ids

    def step(t: int, k: int, a: bytes, b: bytes, c: bytes, d: bytes) -> None:
        add(c0, log_time=t, data=a, publish_time=t, sequence=k)
        add(c1, log_time=t, data=b, publish_time=t, sequence=k)
        add(c2, log_time=t, data=c, publish_time=t, sequence=k)
        add(c3, log_time=t, data=d, publish_time=t, sequence=k)

    def close() -> None:
        w.finish()
        f.close()

    return step, close


def _new_writer(path: Path, chunk: int, threads: int) -> tuple[Any, Any]:
    """The recorder's writer now (fxts_bag.bag_writer): one call into the SDK each."""
    from fxts_bag.bag_writer import BagWriter  # noqa: PLC0415

    w = BagWriter(path, chunk_size=chunk, compression_threads=threads)
    l0, l1, l2, l3 = (w.topic(topic, type_name, []).log for topic, type_name in TOPICS)

    def step(t: int, _k: int, a: bytes, b: bytes, c: bytes, d: bytes) -> None:
        l0(a, t)
        l1(b, t)
        l2(c, t)
        l3(d, t)

    return step, w.close


def _one(make: Any, mix: list[tuple[int, list[bytes]]]) -> dict[str, float]:
    step, close = make()
    n = 4 * len(mix)
    took = array("q", bytes(8 * len(mix)))
    pc = time.perf_counter_ns
    w0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
    for k, (t, (a, b, c, d)) in enumerate(mix):
        s = pc()
        step(t, k + 1, a, b, c, d)
        took[k] = pc() - s
    close()
    w1, c1, p1 = time.perf_counter(), time.thread_time(), time.process_time()
    ordered = sorted(took)
    return {"wall_us": 1e6 * (w1 - w0) / n, "loop_cpu_us": 1e6 * (c1 - c0) / n,
            "process_cpu_us": 1e6 * (p1 - p0) / n, "step_p99_us": ordered[int(0.99 * len(ordered))] / 1e3,
            "step_p999_us": ordered[int(0.999 * len(ordered))] / 1e3, "longest_step_us": ordered[-1] / 1e3}


def writers(*, steps: int = 50_000, rounds: int = 5, chunk: int = LAUNCHER_CHUNK) -> dict[str, Any]:
    """Per-message cost of each writer, interleaved ``rounds`` times over ``steps`` steps; medians."""
    mix = _mix(steps)
    variants = {
        "python_mcap": lambda p: _old_writer(p, chunk),
        "foxglove_sdk_inline": lambda p: _new_writer(p, chunk, 0),
        "foxglove_sdk_1_thread": lambda p: _new_writer(p, chunk, 1),
    }
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in variants}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(rounds):
            for name, make in variants.items():
                path = Path(tmp) / f"{name}.mcap"
                path.unlink(missing_ok=True)
                runs[name].append(_one(lambda make=make, path=path: make(path), mix))
                sizes[name] = path.stat().st_size
    out: dict[str, Any] = {"messages_per_run": 4 * steps, "rounds": rounds, "chunk_bytes": chunk}
    for name, rs in runs.items():
        out[name] = {key: statistics.median(r[key] for r in rs) for key in rs[0]}
        out[name]["file_bytes"] = sizes[name]
        out[name]["wall_us_runs"] = [round(r["wall_us"], 3) for r in rs]
    old = out["python_mcap"]["wall_us"]
    for name in ("foxglove_sdk_inline", "foxglove_sdk_1_thread"):
        out[name]["python_over_this"] = old / out[name]["wall_us"]
    return out


def throughput(*, count: int = 40_000) -> dict[str, float]:
    """Publish ``count`` states into a recorder process; return its throughput and what it kept."""
    from mcap.reader import make_reader  # noqa: PLC0415

    from fxts_bringup.recorder_watch import RecorderWatch  # noqa: PLC0415

    with reserve_domain_id() as domain_id, tempfile.TemporaryDirectory() as tmp:
        tmpd = Path(tmp)
        env = ros_env(domain_id)
        bag = tmpd / "run.mcap"
        status = RecorderWatch(name="bench_recorder_status").connect(domain_id, env=env)
        with open(tmpd / "recorder.log", "wb") as log:
            rec = subprocess.Popen(
                [str(executable("fxts_bag", "fxts_recorder")), "--ros-args", "-p", f"out:={bag}"],
                env=env, stdout=log, stderr=subprocess.STDOUT)
            try:
                status.wait_for(lambda st: st.state == "ready", 20.0)
                pub = subprocess.run([sys.executable, "-m", "bench.bench_recorder", "--publisher", str(count)],
                                     env=env, capture_output=True, text=True, timeout=120,
                                     cwd=Path(__file__).resolve().parent.parent)
                if pub.returncode != 0:
                    msg = f"recorder benchmark publisher failed: {pub.stderr[-2000:]}"
                    raise RuntimeError(msg)
                published = json.loads(pub.stdout.strip().splitlines()[-1])
                rec.send_signal(signal.SIGINT)
                rec.wait(timeout=60)
            finally:
                status.close()
                if rec.poll() is None:
                    rec.kill()
                    rec.wait()
        times = []
        with open(bag, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages(topics=["/segway/state"]):
                times.append(message.log_time)
        span_s = (max(times) - min(times)) / 1e9 if len(times) > 1 else float("nan")
        return {
            "published": published["published"],
            "recorded": len(times),
            "publish_rate_per_s": published["rate_per_s"],
            "recorded_per_s": (len(times) - 1) / span_s if len(times) > 1 else 0.0,
        }


def run() -> dict[str, Any]:
    """Both measurements (``make bench``): the throughput keys at the top, the writers under ``writers``."""
    return {**throughput(), "writers": writers()}


def _publisher(count: int) -> int:
    import rclpy  # noqa: PLC0415
    from fxts_msgs.msg import SegwayState  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from fxts_ros import qos, topics  # noqa: PLC0415

    rclpy.init()
    node = rclpy.create_node("bench_recorder_publisher")
    pub = node.create_publisher(SegwayState, topics.STATE, qos.STREAM)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    msg = SegwayState()
    msg.header.frame_id = "base_link"
    data = []
    for k in range(count):
        msg.step = k
        t = k * 100_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        data.append(serialize_message(msg))
    t0 = time.perf_counter()
    for d in data:
        pub.publish(d)
    elapsed = time.perf_counter() - t0
    pub.wait_for_all_acked(timeout=rclpy.duration.Duration(seconds=30))
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({"published": count, "rate_per_s": count / elapsed}))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--publisher", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, default=40_000)
    ap.add_argument("--writers-only", action="store_true", help="only the writers, side by side")
    ap.add_argument("--steps", type=int, default=50_000, help="lockstep steps per writer run (4 messages each)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=LAUNCHER_CHUNK, help="chunk size [bytes]")
    args = ap.parse_args()
    if args.publisher is not None:
        return _publisher(args.publisher)
    res: dict[str, Any] = {} if args.writers_only else throughput(count=args.count)
    res["writers"] = writers(steps=args.steps, rounds=args.rounds, chunk=args.chunk)
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
