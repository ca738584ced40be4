"""The graph of a run, declared once: its roles, what each publishes and reads, and in which order.

Everything that needs to know the nodes derives from :data:`GRAPH` (or a graph extended from it
with :meth:`Graph.with_role`): the launcher's processes and their start and stop order, the
container's creation order, ``launch.py node``, the lifecycle sequence (configure every managed
node, activate wave by wave, the plant last), the start gates (which readers each stream waits
for), the scenario files' node sections, and the step loop's order. Adding a node is one
:class:`Role` plus the node's own package; nothing else lists the nodes.

Plain data, no ROS: the analysis (scenario files, sweeps) reads it too. Components are named by
``module:Class`` strings and imported only by the process that hosts them.

The step loop (:mod:`fxts_ros.step_loop`) calls the roles with a ``loop`` part each step, in
table order: the plant's ``read`` (``loop="plant"``, state k out), then every ``"boundary"`` role
on a period boundary and every ``"update"`` role, then the plant's ``write`` (the command for k in).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

from fxts_ros import topics

__all__ = ["ESTIMATOR", "FRAMES", "GRAPH", "SENSOR", "Graph", "Role", "Stream", "SHIPPED", "with_estimator", "with_frames"]

Rate = Literal["step", "period", "slow"]
LoopPart = Literal["plant", "update", "boundary", "none"]


@dataclass(frozen=True)
class Stream:
    """A topic a role publishes: its (relative) name, its type ``pkg/msg/Type`` and how often."""

    topic: str
    type_name: str
    rate: Rate = "step"
    """``step``: once per integration step; ``period``: once per planning period; ``slow``: about 1 Hz."""


@dataclass(frozen=True)
class Role:
    """One node of the graph."""

    name: str
    """The node's name (under the run's namespace)."""
    component: str
    """``module:Class`` of the component that plays it (a subclass of ``fxts_ros.component.Component``)."""
    package: str | None = None
    """The ament package that installs its entry point (``lib/<package>/<executable>``)."""
    executable: str | None = None
    """Its entry point: the node alone in a process (a container of one); None: a node alone in its
    process is hosted by ``fxts_container NAME=MODULE:CLASS``."""
    publishes: tuple[Stream, ...] = ()
    subscribes: tuple[str, ...] = ()
    """Topics it reads (relative names, as it subscribes them before any remapping)."""
    remaps: tuple[tuple[str, str], ...] = ()
    """``(from, to)`` topic remappings of this node in this graph (the controller reading an
    estimate in place of the true state, say): the launcher passes them as the node's own
    ``-r NODE:FROM:=TO`` rules, and the graph's readers follow them."""
    managed: bool = True
    """A lifecycle node: the run configures and activates it through its services."""
    activation_wave: int = 0
    """Activated in waves of increasing number (readers first, so that nothing is missed)."""
    loop: LoopPart = "update"
    """Its part in the step loop (see the module docstring); ``none``: driven by messages only."""
    records: bool = False
    """It records every topic (the recorder): every stream waits for it too."""
    remote_able: bool = False
    """It may run on another host (``launch.py run --remote``)."""
    parameters: str | None = None
    """The ROS-free module of its parameter table (``PARAMS``, and ``settings_from`` for the
    scenario check); None: no scenario section."""

    def reads(self) -> tuple[str, ...]:
        """The topics it reads in its graph, its remappings applied."""
        remap = dict(self.remaps)
        return tuple(remap.get(t, t) for t in self.subscribes)


@dataclass(frozen=True)
class Graph:
    """The roles of a run, in creation order (the recorder first: its subscriptions exist before
    anything is published)."""

    roles: tuple[Role, ...]
    _by_name: dict[str, Role] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [r.name for r in self.roles]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            msg = f"the graph names {', '.join(twice)} twice"
            raise ValueError(msg)
        plants = [r.name for r in self.roles if r.loop == "plant"]
        if len(plants) != 1:
            msg = f"a graph has exactly one plant (loop='plant'), got {plants or 'none'}"
            raise ValueError(msg)
        object.__setattr__(self, "_by_name", {r.name: r for r in self.roles})

    # -- roles -----------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Every node, in creation (and start) order."""
        return tuple(r.name for r in self.roles)

    def __getitem__(self, name: str) -> Role:
        return self._by_name[name]

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    @property
    def plant(self) -> Role:
        return next(r for r in self.roles if r.loop == "plant")

    @property
    def recorder(self) -> Role | None:
        return next((r for r in self.roles if r.records), None)

    @property
    def managed(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.roles if r.managed)

    @property
    def remote_able(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.roles if r.remote_able)

    @property
    def with_parameters(self) -> tuple[str, ...]:
        """The nodes a scenario file has a section for."""
        return tuple(r.name for r in self.roles if r.parameters is not None)

    @property
    def stop_order(self) -> tuple[str, ...]:
        """Reverse creation: the recorder last, so the bag gets everything the others sent."""
        return tuple(reversed(self.names))

    def activation_waves(self, nodes: Iterable[str] | None = None) -> list[tuple[str, ...]]:
        """The managed nodes (of ``nodes``) grouped by activation wave, in order."""
        chosen = set(self.managed if nodes is None else nodes)
        waves = sorted({r.activation_wave for r in self.roles if r.managed and r.name in chosen})
        return [tuple(r.name for r in self.roles if r.managed and r.name in chosen and r.activation_wave == w)
                for w in waves]

    def loop_order(self) -> tuple[Role, ...]:
        """The roles the step loop calls between the plant's read and write, in table order."""
        return tuple(r for r in self.roles if r.loop in ("update", "boundary"))

    # -- topics ----------------------------------------------------------------------------------
    def publisher_of(self, topic: str) -> Role | None:
        return next((r for r in self.roles if any(s.topic == topic for s in r.publishes)), None)

    def readers(self, topic: str) -> tuple[str, ...]:
        """The nodes that must read ``topic`` before its publisher sends anything (the recorder too)."""
        return tuple(r.name for r in self.roles if topic in r.reads() or r.records)

    def streams(self) -> tuple[Stream, ...]:
        """Every topic some role publishes (what the recorder expects), in table order."""
        return tuple(s for r in self.roles for s in r.publishes)

    def start_gates(self) -> dict[str, dict[str, object]]:
        """The start-gate parameters of each managed node and of each unmanaged one that publishes
        streams (it holds what it would publish until they are there), in the shapes the nodes
        declare them:
        how many readers each of its streams waits for and, for the plant's state and boundary
        state, which nodes by name (a VOLATILE reader that matched after the first state would
        never see it, and an outside subscriber must not stand in for it)."""
        out: dict[str, dict[str, object]] = {}
        for role in self.roles:
            streams = [s.topic for s in role.publishes if s.rate != "slow"]
            if not role.managed and not streams:
                continue
            if role.loop == "plant":
                state, _clock, boundary = streams
                out[role.name] = {"expected_subscribers": len(self.readers(state)),
                                  "expected_readers": list(self.readers(state)),
                                  "expected_boundary_readers": list(self.readers(boundary))}
            elif len(streams) == 1:
                out[role.name] = {"expected_subscribers": len(self.readers(streams[0]))}
            else:
                out[role.name] = {"expected_subscribers": [len(self.readers(t)) for t in streams]}
        return out

    # -- extending -------------------------------------------------------------------------------
    def with_role(self, role: Role, *, after: str | None = None) -> Graph:
        """This graph with ``role`` added (after the node ``after``, else last)."""
        roles = list(self.roles)
        at = len(roles) if after is None else self.names.index(after) + 1
        roles.insert(at, role)
        return Graph(tuple(roles))

    def without(self, names: Sequence[str]) -> Graph:
        return Graph(tuple(r for r in self.roles if r.name not in names))

    def replaced(self, name: str, **changes: object) -> Graph:
        """This graph with the role ``name`` changed (e.g. ``component=`` a class of your own)."""
        return Graph(tuple(replace(r, **changes) if r.name == name else r for r in self.roles))  # type: ignore[arg-type]


STATE, BOUNDARY_STATE, VOLTAGE = topics.STATE, topics.BOUNDARY_STATE, topics.VOLTAGE
REFERENCE, STATUS = topics.REFERENCE, topics.CONTROLLER_STATUS

GRAPH = Graph((
    Role("fxts_recorder", "fxts_bag.recorder_node:Recorder", "fxts_bag", "fxts_recorder",
         managed=False, loop="none", records=True),
    Role("segway_sim", "segway_sim.node:SegwaySimNode", "segway_sim", "segway_sim",
         publishes=(Stream(STATE, "fxts_msgs/msg/SegwayState"), Stream(topics.CLOCK, "rosgraph_msgs/msg/Clock"),
                    Stream(BOUNDARY_STATE, "fxts_msgs/msg/SegwayState", "period"),
                    Stream(topics.REPOSITION, "fxts_msgs/msg/SegwayState", "slow")),
         subscribes=(VOLTAGE,), activation_wave=1, loop="plant", parameters="segway_sim.parameters"),
    Role("fxts_planner", "fxts_planner.node:PlannerNode", "fxts_planner", "fxts_planner",
         publishes=(Stream(REFERENCE, "fxts_msgs/msg/PlannerReference", "period"),),
         subscribes=(BOUNDARY_STATE,), loop="boundary", remote_able=True, parameters="fxts_planner.parameters"),
    Role("fxts_controller", "fxts_controller.node:ControllerNode", "fxts_controller", "fxts_controller",
         publishes=(Stream(VOLTAGE, "fxts_msgs/msg/VoltageCommand"),
                    Stream(STATUS, "fxts_msgs/msg/ControllerStatus")),
         subscribes=(STATE, REFERENCE), loop="update", remote_able=True, parameters="fxts_controller.parameters"),
))
"""The paper's graph: the recorder, the plant, the planner and the controller."""

SENSOR = Role("segway_sensor", "segway_sim.sensor_node:SensorNode", "segway_sim", "segway_sensor",
              publishes=(Stream(topics.IMU, "sensor_msgs/msg/Imu"), Stream(topics.JOINT_STATES, "sensor_msgs/msg/JointState")),
              subscribes=(STATE,), managed=False, loop="update", parameters="segway_sim.sensor_parameters")
"""The wheel encoders and the IMU (not in the paper's graph): ``GRAPH.with_role(SENSOR, after="segway_sim")``
puts it right after the plant, so that the step loop hands its readings of state k on within step k."""

ESTIMATOR = Role("fxts_estimator", "fxts_estimator.node:EstimatorNode", "fxts_estimator", "fxts_estimator",
                 publishes=(Stream(topics.STATE_ESTIMATE, "fxts_msgs/msg/SegwayState"),
                            Stream(topics.BOUNDARY_STATE_ESTIMATE, "fxts_msgs/msg/SegwayState", "period"),
                            Stream(topics.STATE_COVARIANCE, "fxts_msgs/msg/StateCovariance")),
                 subscribes=(STATE, topics.IMU, topics.JOINT_STATES), managed=False, loop="update",
                 parameters="fxts_estimator.parameters")
"""The EKF (not in the paper's graph): reads the sensor, and of ``segway/state`` only the step, the stamp
and the applied voltage; see :func:`with_estimator`."""


FRAMES = Role("segway_frames", "segway_sim.frames_node:FramesNode", "segway_sim", "segway_frames",
               publishes=(Stream(topics.TF, "tf2_msgs/msg/TFMessage"),
                          Stream(topics.ROBOT_DESCRIPTION, "std_msgs/msg/String", "period")),
               subscribes=(STATE,), managed=False, loop="update", parameters="segway_sim.frames_parameters")
"""The robot in 3D (not in the paper's graph): its transforms from the true state, and its URDF; see
:func:`with_frames`."""


def with_frames(graph: Graph) -> Graph:
    """``graph`` with the frames right after its plant (they read the true state, not an estimate)."""
    return graph.with_role(FRAMES, after=graph.plant.name)


def with_estimator(graph: Graph) -> Graph:
    """``graph`` with the sensor and the estimator after its plant, and the controller and the planner
    reading the estimate (``segway/state_estimate``, ``segway/boundary_state_estimate``) by remapping."""
    out = graph.with_role(SENSOR, after=graph.plant.name).with_role(ESTIMATOR, after=SENSOR.name)
    for name, frm, to in (("fxts_controller", STATE, topics.STATE_ESTIMATE),
                          ("fxts_planner", BOUNDARY_STATE, topics.BOUNDARY_STATE_ESTIMATE)):
        if name in out:
            out = out.replaced(name, remaps=(*out[name].remaps, (frm, to)))
    return out


SHIPPED = with_frames(with_estimator(GRAPH))
"""Every role the stack ships: the paper's graph, the sensor, the estimator and the frames (what
``launch.py node`` can start, and whose latched topics the live view keeps)."""
