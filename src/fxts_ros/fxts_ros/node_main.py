"""The Jazzy ``main()`` shape shared by the fxts nodes, with a clean, loss-free shutdown.

rclpy's own signal handlers shut the context down at once, after which nothing can be published.
We install our own SIGINT/SIGTERM handlers instead, so that on a stop request each node can
publish its final diagnostics and wait until its reliable subscribers (the recorder) have
acknowledged every message before the process exits.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence
from typing import Protocol

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions


class StopFlag:
    """Set by SIGINT/SIGTERM; loops poll it between short waits."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""

    def __call__(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.signal_name = signal.Signals(signum).name


class FxtsNode(Protocol):
    """What ``run`` needs of a node: a loop that returns when asked to stop, and a finish step."""

    def run(self, stop: StopFlag) -> int: ...

    def finish(self) -> None: ...

    def destroy_node(self) -> None: ...


def run(make_node: Callable[[], FxtsNode], args: Sequence[str] | None = None) -> int:
    """Create the node, run its loop until stopped, finish cleanly; return the exit code.

    A configuration error (``ValueError`` raised while building the node) prints one line naming
    the parameter and exits with 2, before anything is published.
    """
    stop = StopFlag()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except ValueError as exc:
            print(f"{sys.argv[0].rsplit('/', 1)[-1]}: configuration error: {exc}", file=sys.stderr)
            return 2
        code = node.run(stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.finish()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
