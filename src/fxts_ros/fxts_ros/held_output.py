"""Output held until its readers are there: the start gate of a node that has no lifecycle of its own.

A node that only reacts (the sensor, the estimator, a user's monitor) cannot wait before its
first message as the plant does: its first message is its answer to one. So it publishes through
a :class:`HeldOutput`: until each of its streams has the subscribers the launcher names
(``expected_subscribers``), what it publishes is kept, in order; once they are all there it goes
out, and from then on every message goes straight to its publisher. Readers in the same process
count at once, outside ones when DDS discovery has matched them (as for :mod:`fxts_ros.gate`).

Nothing else may wake such a node in lockstep (the plant waits for the answer it holds), so its
``poll`` asks :meth:`HeldOutput.next_look` when it should be polled again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

__all__ = ["LOOK_EVERY_S", "HeldOutput"]

LOOK_EVERY_S = 0.005
"""How often held output looks for its readers again (as the plant's start gate does)."""


class _Counted(Protocol):
    def subscriber_count(self) -> int: ...


class HeldOutput:
    """Publishes through ``send`` once each of ``outlets`` has the readers ``counts`` names for it
    (in the same order, as ``expected_subscribers`` lists them; a missing count is 0)."""

    def __init__(self, outlets: Sequence[_Counted], counts: Sequence[int]) -> None:
        padded = ([int(n) for n in counts] + [0] * len(outlets))[:len(outlets)]
        self._wanted = [(pub, n) for pub, n in zip(outlets, padded, strict=True) if n > 0]
        self._held: list[tuple[Callable[[Any], None], Any]] | None = [] if self._wanted else None
        """What was sent before the readers were there, with the call that publishes it; None once
        they are."""

    @property
    def holding(self) -> bool:
        """Whether output is still kept back (messages, or none yet but readers missing)."""
        return self._held is not None

    def send(self, publish: Callable[[Any], None], message: Any) -> None:
        """``publish(message)`` now if the readers are there, else once they are."""
        held = self._held
        if held is None:
            publish(message)
            return
        held.append((publish, message))
        self.release()

    def release(self) -> bool:
        """Publish what is held, in order, if every stream has its readers; whether it is all out."""
        held = self._held
        if held is None:
            return True
        if any(pub.subscriber_count() < n for pub, n in self._wanted):
            return False
        self._held = None
        for publish, message in held:
            publish(message)
        return True

    def next_look(self, now: float) -> float:
        """When the node should be polled again for what it holds: soon while messages wait for
        their readers, never (``inf``) otherwise."""
        if self._held and not self.release():
            return now + LOOK_EVERY_S
        return math.inf
