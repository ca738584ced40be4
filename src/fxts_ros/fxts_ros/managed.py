"""Managed (lifecycle) components: the ROS 2 node lifecycle on top of :class:`Component`.

The plant, the controller and the planner are managed nodes, as nav2's servers and ros2_control's
controllers are: they come up *unconfigured*, and a manager (the launcher, ``launch.py node``, or
any client of the standard ``<node>/change_state`` service) takes them through

* **configure**: read the parameters, validate them together, build the solvers; a refusal is
  logged with its reason and leaves the node unconfigured;
* **activate**: start working (the node's start gate, then publishing);
* **deactivate**: stop publishing and acting on what arrives (the node keeps its state, and
  ``activate`` resumes from it);
* **cleanup**: release the solvers and the run's state (back to unconfigured);
* **shutdown**: release everything; the node is done (the plant's shutdown ends the run).

No transition waits for a peer: every one returns at once (configure builds in milliseconds);
waiting for readers happens in the active state, in the node's start gate. The services are
answered by the host's executor, within ``fxts_ros.event_loop.SERVICE_PERIOD_S``.

Design choice: a node's topics (publishers and subscriptions) are created with the node, not in
``configure``, so that the container routes them in-process once; a node that is not active
publishes nothing on them and ignores what they deliver (counted as ``dropped_inactive``).

Parameters are of two kinds (``Param.read_only`` in each node's table): live ones may change in
any state (validated with the others, applied at once); the others are read by ``configure``
and may change only while the node is unconfigured: a change in another state is refused, with
the reason, as ``ros2 param set`` shows it.
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable
from collections.abc import Sequence
from typing import Any

from lifecycle_msgs.msg import State, Transition
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn

from fxts_ros.component import Component
from fxts_ros.params import Param, configure_time_names, declare, install_validator

__all__ = ["ManagedComponent", "UNCONFIGURED", "INACTIVE", "ACTIVE"]

UNCONFIGURED = "unconfigured"
INACTIVE = "inactive"
ACTIVE = "active"

_TRANSITION_NAMES = {v: k.removeprefix("TRANSITION_").lower() for k, v in vars(Transition).items()
                     if k.startswith("TRANSITION_") and isinstance(v, int)}

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class ManagedComponent(LifecycleNodeMixin, Component):
    """A component with the standard lifecycle states and services (see the module docstring).

    Subclasses put their work in :meth:`configure`, :meth:`activate`, :meth:`deactivate`,
    :meth:`cleanup` and :meth:`poll_active`; ``configure`` refuses by raising ValueError.
    """

    def __init__(self, name: str, *, host: Any, **kwargs: Any) -> None:
        Component.__init__(self, name, host=host, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        self._destroyed = False
        self.is_active = False
        """True in the active state (read on every message: a plain attribute)."""
        self._configured = False
        self._held: dict[str, tuple[Callable[[Any], None], Any]] = {}
        """``while_inactive="latest"``: the newest message per topic that came while inactive."""
        self.refusal = ""
        """Why the last refused transition was refused (empty after a successful one)."""
        self.log_refusals = True
        """Log a refusal (a host that reports it itself, as autostart does, turns this off)."""
        self.dropped_inactive = 0
        """Messages that arrived while the node was not active (ignored)."""
        self.autostart = bool(self.declare_parameter("autostart", False, ParameterDescriptor(
            description="Configure and activate at start, without a lifecycle manager.", read_only=True)).value)
        self._values: Callable[[], dict[str, Any]] = dict
        self._answer_invalid_transitions()

    def _answer_invalid_transitions(self) -> None:
        """rclpy's change_state service raises on a transition the current state does not have
        (rclcpp answers ``success: false``); raising would end the node, so answer like rclcpp."""
        service = self._service_change_state
        answer = service.callback

        def change_state(request: Any, response: Any) -> Any:
            try:
                return answer(request, response)
            except _rclpy.RCLError:
                t = request.transition
                name = t.label or _TRANSITION_NAMES.get(t.id, str(t.id))
                self.refusal = f"no transition {name} from the {self.lifecycle_state} state"
                self.get_logger().warn(f"refused: {self.refusal}")
                response.success = False
                return response

        service.callback = change_state

    def destroy_node(self) -> None:
        """Destroy the node and its lifecycle state machine.

        rclpy's lifecycle mixin leaves the state machine (which holds the node's handle) to the
        garbage collector: while this object lives, the node, its participant and its lifecycle
        services stay on the domain after the context's shutdown, and a later run on the same
        domain id in this process sends its transitions to that ghost (seen: three nodes that
        'did not answer configure'). Destroyed here, the node is gone with the call."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()
        self._destroyed = True

    def declare_table(self, table: Sequence[Param], settings_from: Callable[[dict[str, Any]], object],
                      apply: Callable[[Any], None]) -> dict[str, Any]:
        """Declare the node's parameters (see :mod:`fxts_ros.params`); return their values.

        While the node is configured a change is validated with ``settings_from`` and applied
        with ``apply``; unconfigured, anything is accepted: ``configure`` validates them all.
        """
        values = declare(self, table, managed=True)
        self._values = install_validator(
            self, values, settings_from, apply, configure_time=configure_time_names(table),
            refuse=self.configure_time_change, checked=lambda: self.is_configured)
        return values

    def parameter_values(self) -> dict[str, Any]:
        """The current values of the table's parameters (what :meth:`configure` reads)."""
        return self._values()

    # -- state ---------------------------------------------------------------------------------
    @property
    def lifecycle_state(self) -> str:
        """``unconfigured``, ``inactive``, ``active`` or ``finalized`` (or a transition state);
        ``destroyed`` once :meth:`destroy_node` ran (the state machine is gone with it)."""
        if self._destroyed:
            return "destroyed"
        return str(self._state_machine.current_state[1])

    @property
    def is_configured(self) -> bool:
        """Inactive or active (read on every kept message: a plain attribute behind it)."""
        return self._configured

    # -- hooks for subclasses --------------------------------------------------------------------
    def configure(self) -> None:
        """Read and validate the parameters, build the solvers (raise ValueError to refuse)."""

    def activate(self) -> None:
        """Start working: the next :meth:`poll_active` runs in the active state."""

    def deactivate(self) -> None:
        """Stop working; keep what :meth:`activate` resumes from."""

    def cleanup(self) -> None:
        """Release what :meth:`configure` built and the run's state."""

    def poll_active(self, now: float) -> float:
        """:meth:`Component.poll`, in the active state only."""
        del now
        return math.inf

    # -- Component -------------------------------------------------------------------------------
    def poll(self, now: float) -> float:
        return self.poll_active(now) if self.is_active else math.inf

    def stream_subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: Any, *,
                            samples: bool = False, wanted_cdr: Callable[[bytes], bool] | None = None,
                            while_inactive: str = "drop") -> None:
        """As :meth:`Component.stream_subscription`; what arrives while the node is not active:

        * ``"drop"``: ignored (counted in :attr:`dropped_inactive`);
        * ``"keep"``: delivered once the node is configured (the callback must only store it:
          the plant keeps a command for the state it holds);
        * ``"latest"``: the newest one is held and delivered when the node is activated (the
          state a lockstep plant waits on while the controller or the planner is paused).
        """
        if while_inactive not in ("drop", "keep", "latest"):
            msg = f"while_inactive must be drop, keep or latest, got {while_inactive!r}"
            raise ValueError(msg)

        def deliver(msg: Any) -> None:
            if self.is_active or (while_inactive == "keep" and self._configured):
                callback(msg)
                return
            self.dropped_inactive += 1
            if while_inactive == "latest" and self._configured:
                self._held[topic] = (callback, msg)

        super().stream_subscription(msg_type, topic, deliver, qos, samples=samples, wanted_cdr=wanted_cdr)

    def configure_time_change(self, names: list[str]) -> str | None:
        """Why changing the configure-time parameters ``names`` is refused now, or None."""
        state = self.lifecycle_state
        if not names or state == UNCONFIGURED:
            return None
        return (f"{', '.join(names)} {'is' if len(names) == 1 else 'are'} read when {self.get_name()} is configured: "
                f"change {'it' if len(names) == 1 else 'them'} while the node is unconfigured "
                f"(it is {state}; cleanup first)")

    # -- the transitions (rclpy's callbacks) -------------------------------------------------------
    def _hook(self, name: str, hook: Callable[[], None]) -> TransitionCallbackReturn:
        try:
            hook()
        except ValueError as exc:
            self.refusal = str(exc)
            if self.log_refusals:
                self.get_logger().error(f"{name} refused: {exc}")
            return FAILURE
        except Exception as exc:  # noqa: BLE001 - a bug in a hook: the lifecycle's error path
            self.refusal = f"{name} failed: {type(exc).__name__}: {exc}"
            self.get_logger().error(f"{self.refusal}\n{traceback.format_exc()}")
            return ERROR
        self.refusal = ""
        return SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        del state
        result = self._hook("configure", self.configure)
        self._configured = result == SUCCESS
        return result

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        del state
        result = self._hook("activate", self.activate)
        self.is_active = result == SUCCESS
        if self.is_active:
            held, self._held = self._held, {}
            for callback, msg in held.values():
                callback(msg)
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        del state
        self.is_active = False  # nothing more goes out from here, whatever the hook does
        result = self._hook("deactivate", self.deactivate)
        if result != SUCCESS:
            self.is_active = result == FAILURE  # a refused deactivate leaves the node active
            return result
        diag = getattr(self, "diag", None)
        if diag is not None:
            # Nothing more is published until an activate: the counts are complete (a recorder
            # waits for them from a node on another host, released at the end of a run).
            diag.publish(complete=True)
        return result

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        del state
        result = self._hook("cleanup", self.cleanup)
        if result == SUCCESS:
            self._configured = False
            self._held.clear()
        return result

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        was_configured = state.state_id in (State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE)
        self.is_active = self._configured = False
        result = self._hook("shutdown", self.cleanup) if was_configured else SUCCESS
        if not self.done:
            self.end(0)
        return result

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        del state
        self.is_active = self._configured = False
        self._held.clear()
        self._hook("cleanup after an error", self.cleanup)
        return SUCCESS  # back to unconfigured: a new configure may succeed
