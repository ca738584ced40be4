"""A deactivated node's diagnostics say its counts are complete, not that it finished.

The launcher releases the nodes on other hosts once the plant has *finished* (``final``); a
plant that was only paused (``complete``) must not trigger that, while the recorder's end still
counts a paused node's promises.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message

from fxts_bag.final_counts import FinalCounts
from fxts_ros.diagnostic_keys import COMPLETE, FINAL


def _diag(name: str, mark: str, published: int) -> bytes:
    values = [KeyValue(key=mark, value="1"), KeyValue(key="published:/segway/state", value=str(published))]
    return serialize_message(DiagnosticArray(status=[DiagnosticStatus(name=name, values=values)]))


def test_a_paused_node_is_complete_but_not_finished() -> None:
    counts = FinalCounts()
    counts.note(_diag("/segway_sim", COMPLETE, 10), DiagnosticArray)
    assert counts.nodes() == [] and counts.complete() == ["/segway_sim"]
    assert counts.owed({"/segway/state": 7}, recorded={"/segway/state"}) == {"/segway/state": 3}
    counts.note(_diag("/segway_sim", FINAL, 12), DiagnosticArray)
    assert counts.nodes() == ["/segway_sim"]
    assert counts.owed({"/segway/state": 12}, recorded={"/segway/state"}) == {}
