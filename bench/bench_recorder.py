"""Recorder throughput: how many messages per second fxts_recorder takes and writes to MCAP.

A publisher process sends ``count`` SegwayState messages (pre-serialised CDR, the graph's stream
QoS) as fast as it can; the recorder records them. The rate is the recorded count over the span
of the recorder's receive timestamps (MCAP log times), so start-up and discovery do not count.

Run: ``.venv/bin/python -m bench.bench_recorder`` (prints JSON).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fxts_bringup.processes import executable, ros_env
from fxts_ros.domain import reserve_domain_id

__all__ = ["run"]


def run(*, count: int = 40_000) -> dict[str, float]:
    """Publish ``count`` states into a recorder; return its throughput and what it kept."""
    from mcap.reader import make_reader  # noqa: PLC0415

    with reserve_domain_id() as domain_id, tempfile.TemporaryDirectory() as tmp:
        tmpd = Path(tmp)
        env = ros_env(domain_id)
        status = tmpd / "status.json"
        bag = tmpd / "run.mcap"
        with open(tmpd / "recorder.log", "wb") as log:
            rec = subprocess.Popen(
                [str(executable("fxts_bag", "fxts_recorder")), "--ros-args", "-p", f"out:={bag}",
                 "-p", f"status_file:={status}"], env=env, stdout=log, stderr=subprocess.STDOUT)
            try:
                deadline = time.monotonic() + 20
                while not status.exists() and time.monotonic() < deadline:
                    time.sleep(0.05)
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
                if rec.poll() is None:
                    rec.kill()
                    rec.wait()
        times = []
        with open(bag, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(topics=["/segway/state"]):
                times.append(message.log_time)
        span_s = (max(times) - min(times)) / 1e9 if len(times) > 1 else float("nan")
        return {
            "published": published["published"],
            "recorded": len(times),
            "publish_rate_per_s": published["rate_per_s"],
            "recorded_per_s": (len(times) - 1) / span_s if len(times) > 1 else 0.0,
        }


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
    args = ap.parse_args()
    if args.publisher is not None:
        return _publisher(args.publisher)
    print(json.dumps(run(count=args.count), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
