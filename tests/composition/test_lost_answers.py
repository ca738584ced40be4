"""The lifecycle manager takes a node through its transitions when the node's answers are lost.

Fast DDS drops a service's response when the server has not yet discovered the client's response
reader (within 100 ms of the request), which a whole graph discovering itself at once on a loaded
machine can meet. The node here is a scripted lifecycle server in the test's process that takes
its requests by hand and answers only some: the manager must get to the goal state all the same,
and must still name a node that neither answers nor gets there.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.context import Context

from fxts_bringup import lifecycle_manager
from fxts_bringup.lifecycle_manager import LifecycleError, LifecycleManager
from fxts_ros.domain import discovery_env

GOAL = {1: ("inactive", State.PRIMARY_STATE_INACTIVE), 3: ("active", State.PRIMARY_STATE_ACTIVE)}
"""configure and activate: the state each leads to."""


class LossyNode:
    """``lossy/get_state`` and ``lossy/change_state``, served by a thread of its own.

    ``answer_changes``: whether a transition is answered (it is made either way, unless
    ``stuck``); ``drop_states``: how many get_state answers are lost first.
    """

    def __init__(self, domain: int, *, answer_changes: bool, drop_states: int, stuck: bool = False) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("lossy", context=self.ctx, start_parameter_services=False)
        self.get = self.node.create_service(GetState, "lossy/get_state", lambda r, a: a)
        self.change = self.node.create_service(ChangeState, "lossy/change_state", lambda r, a: a)
        self.label, self.state_id = "unconfigured", State.PRIMARY_STATE_UNCONFIGURED
        self.answer_changes, self.drop_states, self.stuck = answer_changes, drop_states, stuck
        self.asked = {"get_state": 0, "change_state": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _take(self, service, kind):  # noqa: ANN001, ANN202
        with service.handle:
            taken = service.handle.service_take_request(kind.Request)
        return taken if taken is not None and taken[1] is not None else None

    def _serve(self) -> None:
        while not self._stop.is_set():
            taken = self._take(self.change, ChangeState)
            if taken is not None:
                self.asked["change_state"] += 1
                if not self.stuck:
                    self.label, self.state_id = GOAL[taken[0].transition.id]
                if self.answer_changes:
                    self.change.send_response(ChangeState.Response(success=not self.stuck), taken[1])
            taken = self._take(self.get, GetState)
            if taken is not None:
                self.asked["get_state"] += 1
                if self.asked["get_state"] > self.drop_states:
                    answer = GetState.Response()
                    answer.current_state.id, answer.current_state.label = self.state_id, self.label
                    self.get.send_response(answer, taken[1])
            time.sleep(0.002)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def manager(ros_domain: int) -> Iterator[LifecycleManager]:
    m = LifecycleManager(ros_domain, env=discovery_env(ros_domain))
    yield m
    m.close()


def _lossy(request: pytest.FixtureRequest, ros_domain: int, manager: LifecycleManager, **kwargs: object) -> LossyNode:
    node = LossyNode(ros_domain, **kwargs)  # type: ignore[arg-type]
    request.addfinalizer(node.close)
    manager.wait_for(["lossy"], timeout_s=30.0, alive=lambda: None)
    return node


def test_transitions_whose_answers_are_lost_are_seen_done_in_the_nodes_state(request, ros_domain, manager) -> None:  # noqa: ANN001
    node = _lossy(request, ros_domain, manager, answer_changes=False, drop_states=2)
    assert manager.bring_up(["lossy"]) == []
    assert node.label == "active" and node.asked["change_state"] == 2  # each transition asked once
    assert node.asked["get_state"] >= 3  # two looks lost, then the answers
    assert manager.state("lossy") == "active"


def test_a_question_whose_answer_is_lost_is_asked_again(request, ros_domain, manager) -> None:  # noqa: ANN001
    node = _lossy(request, ros_domain, manager, answer_changes=True, drop_states=3)
    assert manager.state("lossy") == "unconfigured"
    assert node.asked["get_state"] == 4


def test_a_node_that_neither_answers_nor_gets_there_is_named(request, ros_domain, manager, monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(lifecycle_manager, "TRANSITION_TIMEOUT_S", 3.0)
    node = _lossy(request, ros_domain, manager, answer_changes=False, drop_states=0, stuck=True)
    with pytest.raises(LifecycleError, match="^lossy did not answer configure within 3 s$"):
        manager.change(["lossy"], "configure")
    assert node.label == "unconfigured" and node.asked["get_state"] >= 2
