"""The recorder's DDS side: discovery, raw subscriptions, re-subscription and de-duplication.

Messages published in the recorder's own process come from the in-process bus
(:mod:`fxts_ros.intra`); everything else comes through the subscriptions kept here.

Known topics are subscribed before anything else starts (reliable, KEEP_ALL, the durability
their publishers offer per ``fxts_ros.qos``); any other topic is picked up by polling the graph
a few times a second (:meth:`Subscriptions.poll_graph`), with a QoS compatible with what its
publishers offer. :meth:`Subscriptions.drain` takes raw messages from every subscription until
none is left: nothing is decoded, the CDR bytes go straight to the bag writer.

A topic gets a second subscription when a publisher appears that offers less than its
subscription asks (best effort, volatile). The stricter one is kept for as long as the topic
lives: a best-effort reader may drop a reliable publisher's messages under load, so replacing it
would lose data. Both receive the reliable publishers' messages; each is written once, keyed by
(source timestamp, publication sequence number), as the subscription that hands it over first
took it (:class:`Dedupe`), so the log (receive) times of one publisher's messages need not follow
their publication order.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fxts_bag.bag_writer import BagTopic
from fxts_bag.own_messages import in_namespace, owner_filter, owners_known, published_by_the_run, publishers_in
from fxts_bag.recorded_topics import import_type, known_topics

__all__ = ["DEDUPE_MARGIN_NS", "DEDUPE_PRUNE_AT", "DEDUPE_WINDOW_NS", "DdsTopic", "Dedupe", "Subscriptions"]

OVERLAP_S = 0.5
"""After a re-subscription: how long both subscriptions receive once the new one has matched
every publisher (a publisher may learn of the new reader a little after the reader learns of it)."""
OVERLAP_MAX_S = 10.0
"""The old subscription goes after this long even if the new one never matched every publisher."""
DEDUPE_MARGIN_NS = 1_000_000_000
"""The written keys are dropped once a message this much newer (source time) than the newest
written while both subscriptions received comes in: every copy the old one could hold is older."""
DEDUPE_WINDOW_NS = 5_000_000_000
"""Keys older than this behind the newest are forgotten (the two copies of a message are taken
within one drain round, milliseconds apart), which bounds the memory."""
DEDUPE_PRUNE_AT = 200_000
"""The key set is pruned when it grows past this many keys."""


class Dedupe:
    """Which messages of a topic with more than one subscription were written already.

    Keys are ``(source timestamp, publication sequence number)``. While the replaced
    subscriptions still receive, every written message's key is kept; once they are gone
    (:meth:`retired`), keys are only looked up, until a message ``DEDUPE_MARGIN_NS`` newer than
    the newest kept one says that no copy can come any more (:attr:`done`).
    """

    __slots__ = ("done", "end_ns", "keys")

    def __init__(self) -> None:
        self.keys: set[tuple[int, int]] = set()
        self.end_ns: int | None = None
        """Set once the replaced subscriptions are gone: a newer source time ends the de-duplication."""
        self.done = False

    def resubscribed(self) -> None:
        """Another subscription joined: keep every written key again (the old keys stay)."""
        self.end_ns = None
        self.done = False

    def retired(self) -> None:
        """The replaced subscriptions are gone (everything they held was taken)."""
        newest = max((key[0] for key in self.keys), default=0)
        self.end_ns = newest + DEDUPE_MARGIN_NS

    def first_copy(self, source_ns: int, sequence: int) -> bool:
        """Whether the message keyed so is to be written (False: its other copy was)."""
        key = (source_ns, sequence)
        keys = self.keys
        if key in keys:
            return False
        if self.end_ns is None:
            keys.add(key)
            if len(keys) > DEDUPE_PRUNE_AT:
                horizon = max(k[0] for k in keys) - DEDUPE_WINDOW_NS
                self.keys = {k for k in keys if k[0] >= horizon}
        elif source_ns > self.end_ns:
            self.done = True
        return True


@dataclass(eq=False)
class DdsTopic:
    """A topic taken from DDS: its subscription, and the ones it replaces."""

    name: str
    type_name: str
    sub: Any
    reliability: ReliabilityPolicy
    durability: DurabilityPolicy
    retired: list[Any] = field(default_factory=list)
    """Subscriptions replaced by ``sub`` that still receive until the new one has matched."""
    dedupe: Dedupe | None = None
    """Since the first re-subscription, until no copy can come any more; None otherwise."""
    resubscribed_at: float = 0.0
    matched_at: float | None = None

    def subscriptions(self) -> list[Any]:
        return [*self.retired, self.sub]


class Subscriptions:
    """The DDS subscriptions of the recorder ``node`` and what they take, handed to the bag.

    ``lane(topic, type_name)`` gives the bag's topic to write a message of ``topic`` into
    (created at its first message); ``exclude``: topics never recorded (the recorder's own
    status).
    """

    def __init__(self, node: Any, *, bus: Any, host: Any, namespace: str, depth: int,
                 lane: Callable[[str, str, int], BagTopic], exclude: Collection[str] = (),
                 guests: bool = False) -> None:
        self._node = node
        self._guests = guests
        self._known = set(known_topics(namespace))
        self._seen: dict[str, int] = {}
        """Publishers of each topic when it was last looked at."""
        self._bus = bus
        self._host = host
        self._namespace = namespace
        self._depth = depth
        self._lane = lane
        self._exclude = set(exclude)
        self.topics: dict[str, DdsTopic] = {}
        self.skipped: dict[str, str] = {}
        """Topics that cannot be recorded: ``{topic: why}`` (a type that cannot be imported)."""
        self.not_ours = 0
        """Messages on a shared topic from another namespace's node (not recorded)."""

    # --- subscribing --------------------------------------------------------------------------

    def subscribe_known(self) -> None:
        """The known topics that no node of this process publishes (the bus has the others)."""
        for name, (type_name, durability) in known_topics(self._namespace).items():
            if not self._bus.outlets(name):
                self._subscribe(name, type_name, ReliabilityPolicy.RELIABLE, durability)

    def _subscribe(self, name: str, type_name: str, reliability: ReliabilityPolicy,
                   durability: DurabilityPolicy) -> None:
        node = self._node
        try:
            cls = import_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            if name not in self.skipped:
                self.skipped[name] = f"{type_name}: {exc}"
                node.get_logger().warning(f"not recording {name}: cannot import {type_name} ({exc})")
            return
        if self._depth > 0:
            profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth, reliability=reliability,
                                 durability=durability)
        else:
            profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliability, durability=durability)
        sub = node.create_subscription(cls, name, lambda _msg: None, profile, raw=True)
        old = self.topics.get(name)
        if old is None:
            self.topics[name] = DdsTopic(name, type_name, sub, reliability, durability)
        else:
            # Both receive until the new one has matched every publisher (see _retire); from now
            # on every written message is keyed, so the copy the other subscription takes is skipped.
            old.retired.append(old.sub)
            old.sub, old.reliability, old.durability = sub, reliability, durability
            if old.dedupe is None:
                old.dedupe = Dedupe()
            else:
                old.dedupe.resubscribed()
            old.resubscribed_at, old.matched_at = time.monotonic(), None
        if self._bus.outlets(name):
            self._host.local_dds_subscription(name)

    def _retire(self, topic: DdsTopic, publishers: int) -> None:
        """Drop the replaced subscriptions once the new one has matched every publisher.

        A replaced subscription that is stricter than the new one in reliability is never dropped
        (see the module docstring): only durability-only replacements are retired.
        """
        if any(old.qos_profile.reliability == ReliabilityPolicy.RELIABLE for old in topic.retired) and (
            topic.reliability != ReliabilityPolicy.RELIABLE
        ):
            return
        now = time.monotonic()
        if topic.matched_at is None and topic.sub.get_publisher_count() >= publishers:
            topic.matched_at = now
        overlap_done = topic.matched_at is not None and now - topic.matched_at >= OVERLAP_S
        if not (overlap_done or now - topic.resubscribed_at >= OVERLAP_MAX_S):
            return
        for old in topic.retired:
            self._take(topic, old, 1 << 62)  # everything it still holds, before it goes
        for old in topic.retired:
            self._node.destroy_subscription(old)
            if self._bus.outlets(topic.name):
                self._host.local_dds_subscription(topic.name, -1)
        topic.retired.clear()
        if topic.dedupe is not None:
            topic.dedupe.retired()

    def poll_graph(self) -> None:
        """Subscribe to new topics; re-subscribe where a publisher's offer is incompatible.

        A topic whose publishers are the same as last time (by count; nothing is retiring) is not
        looked at again: the endpoints' QoS lists cost far more than the count (a 10 kHz loop in
        the same process waits for them)."""
        node, ns = self._node, self._namespace
        seen = self._seen
        for name, types in node.get_topic_names_and_types():
            if len(types) != 1 or name in self.skipped or name in self._exclude or not in_namespace(name, ns):
                continue
            count = node.count_publishers(name)
            known = self.topics.get(name)
            if seen.get(name) == count and (known is None or not known.retired):
                continue
            infos = node.get_publishers_info_by_topic(name)
            # Marked as looked at only when the endpoint list agrees with the count and names every
            # publisher's node: the three are read from discovery at different moments (DDS lists a
            # participant's endpoints before it says which node they belong to), and a publisher
            # taken for a guest's or for one of this process's would never be looked at again.
            seen[name] = count if len(infos) == count and owners_known(infos) else -1
            outlets = self._bus.outlets(name)
            if name not in self.topics and outlets and publishers_in(infos, ns) <= len(outlets):
                continue  # published in this process only (in this namespace): the bus delivers it
            topic = self.topics.get(name)
            if topic is not None and topic.retired:
                self._retire(topic, len(infos))
            if not infos:
                continue
            if topic is None and not (self._guests or name in self._known or published_by_the_run(infos, ns)):
                continue  # a guest's own topic (another namespace's node publishes it, none of ours)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            reliability = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
            durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
            if topic is None:
                self._subscribe(name, types[0], reliability, durability)
                continue
            too_strict = (
                topic.reliability == ReliabilityPolicy.RELIABLE and not reliable
            ) or (topic.durability == DurabilityPolicy.TRANSIENT_LOCAL and not latched)
            if too_strict:
                node.get_logger().info(f"{name}: a publisher offers less; re-subscribing compatibly")
                self._subscribe(name, topic.type_name, reliability, durability)

    # --- taking -------------------------------------------------------------------------------

    def drain(self) -> int:
        """Take everything waiting on every subscription once round; return how many were taken."""
        taken = 0
        for topic in list(self.topics.values()):
            if topic.retired:
                taken += sum(self._take(topic, sub, 2000) for sub in topic.subscriptions())
            else:
                taken += self._take(topic, topic.sub, 2000)
        return taken

    def _take(self, topic: DdsTopic, sub: Any, limit: int) -> int:
        """Write up to ``limit`` messages waiting on ``sub``; return how many were taken."""
        take = sub.handle.take_message
        cls = sub.msg_type
        is_echo = self._bus.is_echo if self._bus.outlets(topic.name) else None
        ours = owner_filter(topic.name, self._namespace, cls)
        lane: BagTopic | None = None
        taken = 0
        while taken < limit:
            got = take(cls, True)
            if got is None:
                break
            taken += 1
            data, info = got
            if is_echo is not None and is_echo(topic.name, data):
                continue  # this process's own message, recorded from the bus already
            if ours is not None and not ours(data):
                self.not_ours += 1  # another namespace's node on a shared topic
                continue
            dedupe = topic.dedupe
            if dedupe is not None:
                source = info["source_timestamp"]
                if source:
                    if not dedupe.first_copy(source, info["publication_sequence_number"]):
                        continue  # the other subscription's copy was written already
                    if dedupe.done:
                        topic.dedupe = None
            recv = info["received_timestamp"]
            if lane is None:
                lane = self._lane(topic.name, topic.type_name, recv)
            lane.log(data, recv)
            lane.count += 1
            if lane.after is not None:
                lane.after(lane, data, recv)
        return taken

    def wait_handles(self) -> list[Any]:
        """Every subscription (the host blocks on them while the recorder is idle)."""
        return [sub for t in self.topics.values() for sub in t.subscriptions()]
