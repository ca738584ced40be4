"""Independent points (closed-loop experiments) run on Dask distributed, each result kept on disk as it arrives.

Used by ``launch.py sweep`` and ``launch.py study``. Without a scheduler address the points run
on a local cluster (``distributed.LocalCluster``: one single-threaded worker process per core,
started and stopped here, nothing to set up); with ``--scheduler tcp://HOST:8786`` they run on a
cluster someone started (``dask scheduler`` on one machine, ``dask worker tcp://HOST:8786`` on each
other, every worker with this workspace installed the same way). Why Dask and not Ray: it is pure
Python with a light wheel, its local cluster needs no daemon and its remote one is two commands;
the points are independent, seconds-long tasks, for which Dask's scheduler is all we need.

The results file (``points.jsonl`` in the output directory) is a header line naming what is run
(``{"identity": ...}``) and then one line per finished point, ``{"key": ..., "result": ...}``,
written by this process with one ``write`` and flushed to disk (``fsync``) before the next is
awaited. A run that is killed keeps every point it finished; run again with the same arguments it
skips them and runs the rest, and the final table is the one an uninterrupted run writes. A
torn last line (killed mid-write) is dropped. A file with another identity is refused.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["LOOPS", "RESULTS_FILE", "EngineError", "PointError", "Progress", "add_options", "loop_choice", "run_cli",
           "run_points"]

RESULTS_FILE = "points.jsonl"


class EngineError(RuntimeError):
    """The points cannot be run (bad scheduler address, a results file of another run); one line."""


class PointError(RuntimeError):
    """A point failed on its worker (an error in the code it ran, a worker lost again and again); one line."""


def _read(path: Path, identity: dict[str, Any]) -> dict[str, Any]:
    """The results already in ``path`` by key; drops a torn last line; raises on another identity."""
    if not path.exists():
        return {}
    raw = path.read_bytes()
    good = raw[: raw.rfind(b"\n") + 1]  # a line is only complete with its newline
    lines = good.decode().splitlines()
    if not lines:
        path.write_bytes(b"")
        return {}
    try:
        head = json.loads(lines[0])["identity"]
    except (ValueError, KeyError, TypeError):
        msg = f"{path} is not a results file of launch.py (remove it or choose another --out)"
        raise EngineError(msg) from None
    if head != identity:
        differ = sorted(k for k in {*head, *identity} if head.get(k) != identity.get(k))
        msg = (f"{path} holds the results of another run (different {', '.join(differ)}): remove it or "
               "choose another --out")
        raise EngineError(msg)
    if len(good) < len(raw):
        with path.open("r+b") as fh:  # drop the torn line so the next append starts a fresh one
            fh.truncate(len(good))
    done = {}
    for line in lines[1:]:
        item = json.loads(line)
        done[_key(item["key"])] = item["result"]
    return done


def _key(key: Any) -> str:
    return json.dumps(key, sort_keys=True)


def _client(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster  # noqa: PLC0415 - seconds of imports, only when run

    if scheduler is None:
        # The workers inherit an ignored SIGINT: Ctrl-C reaches the whole process group, and only this
        # process should act on it (stop the cluster, keep the results); each worker would print a traceback.
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            # The workers' own logs off too: a failed point is reported by its future, in one line
            # (run_cli), and a worker losing its scheduler as Ctrl-C stops the cluster logged a
            # traceback at ERROR level from its heartbeat.
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.CRITICAL)
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        msg = f"cannot reach the Dask scheduler at {scheduler!r}: {first}"
        raise EngineError(msg) from None


def run_points(
    fn: Callable[..., dict[str, Any]],
    points: Sequence[tuple[Any, Any]],
    *,
    shared: Any,
    out_dir: Path,
    identity: dict[str, Any],
    workers: int,
    scheduler: str | None,
    progress: Callable[[int, int, int, list[dict[str, Any]]], None],
) -> list[dict[str, Any]]:
    """``fn(shared, payload)`` for every ``(key, payload)`` of ``points``; the results in their order.

    ``key`` is JSON (it names the point in the results file); ``shared`` goes to every call (the
    settings common to all points). ``progress(done, total, resumed, results)`` is called once
    after the results file is read and after every finished point.
    """
    identity = json.loads(json.dumps(identity))  # as it reads back from the file (lists, not tuples)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULTS_FILE
    done = _read(path, identity)
    keys = [_key(k) for k, _ in points]
    todo = [(k, p) for (k, p), kk in zip(points, keys, strict=True) if kk not in done]
    resumed = len(points) - len(todo)
    results = [done[kk] for kk in keys if kk in done]
    progress(resumed, len(points), resumed, results)
    if todo:
        fresh = not path.exists() or path.stat().st_size == 0
        client, cluster = _client(scheduler, workers)
        try:
            with path.open("a") as fh:
                if fresh:
                    _append(fh, {"identity": identity})
                from distributed import as_completed  # noqa: PLC0415

                futures = {client.submit(fn, shared, payload, pure=False): key for key, payload in todo}
                for fut in as_completed(futures):
                    try:
                        result = fut.result()
                    except Exception as exc:  # raised on the worker, or the worker lost (KilledWorker)
                        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                        msg = f"run {json.dumps(futures[fut])} failed: {type(exc).__name__}: {text}"
                        raise PointError(msg) from None
                    _append(fh, {"key": futures[fut], "result": result})
                    done[_key(futures[fut])] = result
                    results.append(result)
                    progress(len(results), len(points), resumed, results)
        except KeyboardInterrupt:
            # Tearing down a cluster in the middle of its work makes distributed and tornado log
            # errors of their own shutdown (futures cancelled under them): the user asked for
            # the stop, and the one line of run_cli says what was kept.
            logging.disable(logging.CRITICAL)  # the process ends with that line: nothing else to log
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return [done[kk] for kk in keys]


def _append(fh: Any, item: dict[str, Any]) -> None:
    fh.write(json.dumps(item) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


class Progress:
    """A sweep's or study's progress (:mod:`fxts_analysis.progress`: a bar on a terminal, elsewhere
    a ``[prog] k / M runs`` line at most every ``line_every_s``), and a line when it resumes."""

    def __init__(self, prog: str, describe: Callable[[list[dict[str, Any]]], str], *,
                 line_every_s: float = 5.0) -> None:
        self._prog, self._describe, self._every = prog, describe, line_every_s
        self._shown: Any = None

    def __call__(self, k: int, total: int, resumed: int, results: list[dict[str, Any]]) -> None:
        from fxts_analysis.progress import Progress as Shown  # noqa: PLC0415

        if self._shown is None:
            if resumed:
                print(f"[{self._prog}] resuming: {resumed} of {total} runs already done", file=sys.stderr,
                      flush=True)
            self._shown = Shown(total, label="", unit="runs", stream=sys.stderr, line_every_s=self._every,
                                prefix=f"[{self._prog}] ")
        self._shown.update(k, self._describe(results))
        if k == total:
            self.close()

    def close(self) -> None:
        """End the bar (also after a failure or an interruption)."""
        if self._shown is not None:
            self._shown.close()
            self._shown = None


LOOPS = {"auto": None, "compiled": True, "python": False}
"""``--loop`` choices: the ``compiled`` argument of :func:`fxts_analysis.closed_loop.run_closed_loop`."""


def loop_choice(name: str, controllers: Sequence[Any]) -> bool | None:
    """The ``compiled`` argument for ``--loop name``; ``compiled`` for a controller the compiled steps do not
    cover (``fxts_analysis.compiled_loop.supports``) raises :class:`EngineError`."""
    from fxts_analysis.compiled_loop import supports  # noqa: PLC0415

    if name == "compiled" and not all(supports(c) for c in controllers):
        msg = "--loop compiled covers the closed-form QP only (not solver=osqp): use --loop auto or python"
        raise EngineError(msg)
    return LOOPS[name]


def add_options(ap: argparse.ArgumentParser) -> None:
    """The options of a command that runs points: where (``--workers``, ``--scheduler``) and how (``--loop``)."""
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="worker processes of the local cluster (ignored with --scheduler)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786, whose workers run the points "
                         "(default: a local cluster of --workers processes, started and stopped here)")
    ap.add_argument("--loop", choices=list(LOOPS), default="auto",
                    help="the closed loop's steps compiled with numba or in Python (bit-identical results); "
                         "auto: compiled where it covers the controller")


def run_cli(
    fn: Callable[..., dict[str, Any]], points: Sequence[tuple[Any, Any]], *, shared: Any, args: argparse.Namespace,
    identity: dict[str, Any], progress: Callable[[int, int, int, list[dict[str, Any]]], None], prog: str,
) -> list[dict[str, Any]] | int:
    """:func:`run_points` for a command line: the results, or the exit code after one line on stderr
    (1: a point failed; 2: the points cannot be run as asked; 130: interrupted; the finished points are kept)."""
    try:
        return run_points(fn, points, shared=shared, out_dir=args.out, identity=identity, workers=args.workers,
                          scheduler=args.scheduler, progress=progress)
    except EngineError as exc:
        _close(progress)
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except PointError as exc:
        _close(progress)
        print(f"{prog}: {exc}; the finished runs are kept in {args.out / RESULTS_FILE}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _close(progress)
        print(f"{prog}: interrupted; the finished runs are kept in {args.out / RESULTS_FILE}: run the same "
              "command again to resume", file=sys.stderr)
        return 130


def _close(progress: Any) -> None:
    close = getattr(progress, "close", None)
    if close is not None:
        close()
