"""QoS profiles of the fxts graph, chosen once here and injected into the nodes.

Every stream is reliable with a deep history: in lockstep the plant waits for each command, so
depth only matters for the recorder, which must never lose a message even when it lags behind
by a few thousand samples (a reliable KEEP_LAST writer drops samples older than its depth).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STREAM_DEPTH = 20000

STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Publishers of state, voltage, controller status and /clock (one message per integration step).

TRANSIENT_LOCAL: a subscriber that matches late (the recorder) still gets every sample."""

STREAM_SUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Subscriptions of the controller and planner to the state: only what is new matters."""

STREAM_SUB_LATE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""The plant's command subscription: a command sent before discovery matched is still received."""

REFERENCE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Planner references: a late-joining controller still receives the latest plans."""

DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""/diagnostics at about 1 Hz, plus one final message per node at shutdown.

TRANSIENT_LOCAL: a node's first status goes out before discovery has matched the recorder."""
