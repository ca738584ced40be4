"""Scenarios: ROS 2 parameter files of the three nodes, ``--set`` overrides, and their validation.

A scenario is a ROS 2 parameter-file YAML (``node: {ros__parameters: {...}}``) for
``segway_sim``, ``fxts_planner`` and ``fxts_controller``, plus an optional ``fxts_launch``
mapping for the launcher itself (``name``, ``description``, ``duration_s``, ``base``). ``paper1``
and ``paper2`` are built in (``config/``), and so are ``robust1`` and ``robust2``: the paper's two
scenarios (``base: paper1``, ``base: paper2``) under the same labelled deviations. A file with
``base: NAME`` starts from the built-in scenario NAME and overrides only the parameters it names. Everything is checked before any process starts; a
problem raises :class:`ScenarioError` with one line that says what to change.
"""

from __future__ import annotations

import copy
import difflib
import importlib
import math
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from fxts_ros.graph import ESTIMATOR, FRAMES, GRAPH, SENSOR, SHIPPED, Graph, with_estimator, with_frames

from fxts_analysis.yamlfile import read_yaml
from fxts_ros.numbers import as_number, is_number, load_yaml, number_text

__all__ = ["NODES", "SHARED", "Scenario", "ScenarioError", "Numbers", "builtin_names", "coerce", "load", "nearest"]

NODES = GRAPH.with_parameters
"""The nodes a scenario has a section for (the graph's nodes with a parameter table)."""
LAUNCH_KEY = "fxts_launch"
LAUNCH_KEYS = ("name", "description", "duration_s", "base", "estimator", "frames")
"""What a scenario's ``fxts_launch`` section may hold."""
ESTIMATED = (SENSOR.name, ESTIMATOR.name)
"""The nodes ``fxts_launch.estimator: true`` adds (:func:`fxts_ros.graph.with_estimator`)."""
ADDED_BY = {**{n: "fxts_launch.estimator: true" for n in ESTIMATED}, FRAMES.name: "fxts_launch.frames: true"}
"""Each node a scenario key adds, and the key."""
PARAMS_KEY = "ros__parameters"
NS_PER_S = 1_000_000_000

class ScenarioError(ValueError):
    """A scenario or an override is invalid; the message is one line for the user."""


def config_dir() -> Path:
    """Directory of the built-in scenarios (the source tree, else the install prefix)."""
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "fxts_analysis" / "config"


def builtin_names() -> list[str]:
    return sorted(p.stem for p in config_dir().glob("*.yaml"))


def node_table(node: str, graph: Graph = GRAPH) -> dict[str, Any]:
    """``{param: default}`` of a node, from its own ``PARAMS`` table (ROS-free: ``NODE.parameters``)."""
    module = importlib.import_module(graph[node].parameters or f"{node}.parameters")
    return {p.name: p.default for p in module.PARAMS}


@dataclass(frozen=True)
class Numbers:
    """The scenario's numbers the summary and plots need (SI units)."""

    name: str
    controller_mode: str
    period_s: float
    dt_s: float
    c: float
    d: float
    x_t_bounds: tuple[float, float, float, float]
    u_max: float
    um_max: float
    duration_s: float
    mode: str = "lockstep"
    """The plant's pacing: ``lockstep`` or ``realtime``."""
    plant: dict[str, Any] | None = None
    """The plant's true values (:func:`segway_sim.realism.describe`): its input delay, model and disturbance."""


@dataclass
class Scenario:
    """A validated scenario: per-node parameters and launcher settings."""

    name: str
    description: str
    duration_s: float
    params: dict[str, dict[str, Any]]
    source: str
    defaults: dict[str, dict[str, Any]]
    graph: Graph = GRAPH
    """The nodes it runs: the paper's graph, or with ``fxts_launch.estimator`` the sensor and the estimator too."""

    def value(self, node: str, name: str) -> Any:
        """The value a node will run with: the scenario's, else the node's default."""
        if name in self.params[node]:
            return self.params[node][name]
        return self.defaults[node].get(name)

    def numbers(self) -> Numbers:
        sim, plan, ctl = ({k: self.value(n, k) for k in {*self.params[n], *self.defaults[n]}} for n in NODES)
        return Numbers(
            name=self.name,
            controller_mode=str(ctl.get("mode", "fxt")),
            period_s=float(plan["period_s"]),
            dt_s=float(sim["dt"]),
            c=float(plan["c"]),
            d=float(plan["d"]),
            x_t_bounds=tuple(float(b) for b in plan["x_t_bounds"]),  # type: ignore[arg-type]
            u_max=float(sim["u_max"]),
            um_max=float(plan["um_max"]),
            duration_s=self.duration_s,
            mode=str(sim.get("mode", "lockstep")),
            plant=plant_description(sim),
        )

    def params_yaml(self, namespace: str = "/") -> str:
        """The parameter file handed to every node (under ``namespace``, its sections are named
        ``/ns/node``: a plain ``node`` section matches only a node in the root namespace)."""
        ns = "" if namespace == "/" else namespace
        doc = {f"{ns}/{n}" if ns else n: {"ros__parameters": self.params[n]} for n in self.params}
        return yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)


def plant_description(sim: dict[str, Any]) -> dict[str, Any]:
    """``segway_sim``'s true values from its parameters (the realism ones, ``dt`` and ``u_max``)."""
    from segway_sim.realism import FIELDS, describe  # noqa: PLC0415 - the plant's package, only when asked
    from segway_sim.settings import PlantSettings  # noqa: PLC0415

    keep = {k: v for k, v in sim.items() if k in (*FIELDS, "dt", "u_max")}
    return describe(PlantSettings.from_mapping(keep))


def nearest(name: str, known: Iterable[str]) -> str:
    """`` (did you mean X?)`` for the closest of ``known``, or nothing."""
    close = difflib.get_close_matches(str(name), list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _body(node: str, body: Any, source: str) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of a node's section; any other key is an error."""
    if not isinstance(body, dict):
        msg = f"{node} in {source!r} must be a mapping with a ros__parameters mapping"
        raise ScenarioError(msg)
    for key in body:
        if key != PARAMS_KEY:
            msg = (f"unknown key {node}.{key} in {source!r}{nearest(key, [PARAMS_KEY])}: a node's section holds "
                   f"only {PARAMS_KEY}")
            raise ScenarioError(msg)
    params = body.get(PARAMS_KEY) or {}
    if not isinstance(params, dict):
        msg = f"{node}.{PARAMS_KEY} in {source!r} must be a mapping of parameter names to values"
        raise ScenarioError(msg)
    return params


def _read(name_or_path: str) -> tuple[dict[str, Any], str]:
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") or path.exists()):
        path = config_dir() / f"{name_or_path}.yaml"
        if not path.is_file():
            msg = (f"unknown scenario {name_or_path!r}{nearest(name_or_path, builtin_names())}: built in are "
                   f"{', '.join(builtin_names())}, or give a path to a .yaml parameter file")
            raise ScenarioError(msg)
    if not path.exists():
        msg = f"scenario file {str(path)!r} does not exist"
        raise ScenarioError(msg)
    doc = read_yaml(path, "scenario", ScenarioError)
    if not isinstance(doc, dict):
        msg = f"scenario file {str(path)!r} must be a mapping of node names to {{ros__parameters: ...}}"
        raise ScenarioError(msg)
    return doc, str(path)


def _with_base(doc: dict[str, Any], launch: dict[str, Any], source: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """Merge a scenario onto the built-in scenario its ``fxts_launch.base`` names (one level)."""
    base = launch["base"]
    if not isinstance(base, str) or base not in builtin_names():
        msg = f"{LAUNCH_KEY}.base in {source!r} must name a built-in scenario ({', '.join(builtin_names())}), got {base!r}"
        raise ScenarioError(msg)
    base_doc, base_source = _read(base)
    base_doc = copy.deepcopy(base_doc)
    base_launch = base_doc.pop(LAUNCH_KEY, None) or {}
    if "base" in base_launch:
        msg = f"{LAUNCH_KEY}.base in {source!r}: {base!r} has a base of its own (one level only)"
        raise ScenarioError(msg)
    for node, body in doc.items():
        params = _body(node, body, source)
        merged = base_doc.setdefault(node, {"ros__parameters": {}})
        if not isinstance(merged, dict) or not isinstance(merged.get("ros__parameters", {}), dict):
            msg = f"{node} in {base_source!r} must be a mapping with a ros__parameters mapping"
            raise ScenarioError(msg)
        merged.setdefault("ros__parameters", {}).update(params)
    return base_doc, {**base_launch, **{k: v for k, v in launch.items() if k != "base"}}


SHARED = {
    "period_s": ("fxts_planner", "fxts_controller", "segway_sim"),
    "c": ("fxts_planner", "fxts_controller"),
    "d": ("fxts_planner", "fxts_controller"),
    "u_max": ("segway_sim", "fxts_controller"),
}
"""Values several nodes hold and must agree on: ``--set NAME=VALUE`` (no node) sets every one."""


def parse_set(item: str) -> tuple[str | None, str, Any]:
    """``NODE.PARAM=VALUE`` or ``PARAM=VALUE`` (node None: a value the nodes share, or a parameter
    only one node has), with VALUE parsed as YAML (``[1, 2]``, ``true``, ``0.5``, ``1e-4``, ``fxt``)."""
    key, sep, raw = item.partition("=")
    node, dot, param = key.strip().partition(".")
    if not dot:
        node, param = "", node
    if not sep or (dot and not node) or not param or not raw.strip():
        msg = (f"malformed --set {item!r}: expected NODE.PARAM=VALUE (e.g. fxts_controller.mode=exponential) "
               "or PARAM=VALUE for a value the nodes share (e.g. c=0.01)")
        raise ScenarioError(msg)
    try:
        value = load_yaml(raw)
    except yaml.YAMLError:
        msg = f"malformed --set {item!r}: the value is not valid YAML"
        raise ScenarioError(msg) from None
    return node or None, param, value


def _owners(node: str | None, param: str, tables: dict[str, dict[str, Any]], item: str) -> tuple[str, ...]:
    """The nodes ``--set item`` sets ``param`` on (raises ScenarioError when that is unclear)."""
    nodes = tuple(tables)  # the scenario's graph's nodes
    if node is not None:
        if node not in nodes:
            hint = f" ({ADDED_BY[node]} adds it)" if node in ADDED_BY else ""
            msg = f"unknown node {node!r} in --set {item!r}{nearest(node, nodes)}{hint}: the nodes are {', '.join(nodes)}"
            raise ScenarioError(msg)
        return (node,)
    if param in SHARED:
        return SHARED[param]
    owners = tuple(n for n in nodes if param in tables[n])
    if len(owners) == 1:
        return owners
    if owners:
        msg = (f"--set {item!r}: {param} is a parameter of {' and '.join(owners)}, not one shared value: "
               f"name the node, e.g. --set {owners[-1]}.{param}=...")
        raise ScenarioError(msg)
    every = sorted({p for n in nodes for p in tables[n]})
    msg = (f"unknown parameter {param!r} in --set {item!r}{nearest(param, every)}: give NODE.PARAM=VALUE, or "
           f"PARAM=VALUE for a value the nodes share ({', '.join(SHARED)}) or a parameter of one node only")
    raise ScenarioError(msg)


def coerce(node: str, param: str, value: Any, default: Any) -> Any:
    """Make ``value`` the type ROS will demand (ints where doubles are declared are fine, numbers
    in any written form, never a non-finite one)."""
    where = f"{node}.{param}"

    def fail(want: str) -> ScenarioError:
        return ScenarioError(f"{where} must be {want}, got {value!r}")

    def finite(x: float) -> float:
        if not math.isfinite(x):
            raise ScenarioError(f"{where} must be finite, got {number_text(x)}")
        return x

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail("true or false")
        return value
    if isinstance(default, int):
        number = as_number(value)
        if isinstance(number, float) and math.isfinite(number) and number.is_integer():
            number = int(number)
        if not isinstance(number, int):
            raise fail("an integer")
        return number
    if isinstance(default, float):
        number = as_number(value)
        if number is None:
            raise fail("a number")
        return finite(float(number))
    if isinstance(default, str):
        if is_number(value):
            return str(value)  # e.g. exp_rate_rule: a rule's name or a number
        if not isinstance(value, str):
            raise fail("a string")
        return value
    if isinstance(default, (list, tuple)):
        if not isinstance(value, list):
            raise fail("a list, e.g. [1.0, 0.0]")
        if default and all(isinstance(x, float) for x in default):
            numbers = [as_number(x) for x in value]
            if any(x is None for x in numbers):
                raise fail("a list of numbers")
            if not all(math.isfinite(x) for x in numbers):  # type: ignore[arg-type]
                raise ScenarioError(f"{where} must be finite numbers, got [{', '.join(map(number_text, map(float, numbers)))}]")
            return [float(x) for x in numbers]  # type: ignore[arg-type]
        return value
    return value


def load(
    name_or_path: str,
    *,
    overrides: Iterable[str] = (),
    duration_s: float | None = None,
    mode: str | None = None,
    graph: Graph = GRAPH,
) -> Scenario:
    """Read, override and validate a scenario for ``graph``'s nodes. Raises :class:`ScenarioError`."""
    doc, source = _read(name_or_path)
    doc = copy.deepcopy(doc)
    launch = doc.pop(LAUNCH_KEY, None) or {}
    if not isinstance(launch, dict):
        msg = f"{LAUNCH_KEY} in {source!r} must be a mapping (name, description, duration_s, base)"
        raise ScenarioError(msg)
    for key in launch:
        if key not in LAUNCH_KEYS:
            msg = (f"unknown key {LAUNCH_KEY}.{key} in {source!r}{nearest(key, LAUNCH_KEYS)}: "
                   f"known are {', '.join(LAUNCH_KEYS)}")
            raise ScenarioError(msg)
    if "base" in launch:
        doc, launch = _with_base(doc, launch, source)
    graph = _graph_of(doc, launch, source, graph)
    nodes = graph.with_parameters
    tables = {n: node_table(n, graph) for n in nodes}
    params: dict[str, dict[str, Any]] = {n: {} for n in nodes}
    for node, body in doc.items():
        if node not in nodes:
            hint = f" ({ADDED_BY[node]} adds it)" if node in ADDED_BY else ""
            msg = (f"unknown node {node!r} in {source!r}{nearest(node, [*nodes, LAUNCH_KEY])}{hint}: the nodes are "
                   f"{', '.join(nodes)}")
            raise ScenarioError(msg)
        params[node].update(_body(node, body, source))
    set_by: dict[tuple[str, str], tuple[str, tuple[str, ...]]] = {}  # (node, param): the --set, its nodes
    for item in overrides:
        node, param, value = parse_set(item)
        owners = _owners(node, param, tables, item)
        for owner in owners:
            params[owner][param] = value
            set_by[owner, param] = (item, owners if node is None else ())
    for node in nodes:
        known = tables[node]
        for param, value in list(params[node].items()):
            if param not in known:
                names = ", ".join(sorted(known))
                msg = f"unknown parameter {node}.{param}{nearest(param, known)} (known: {names})"
                raise ScenarioError(msg)
            try:
                params[node][param] = coerce(node, param, value, known[param])
            except ScenarioError as exc:
                if (node, param) not in set_by:
                    raise
                item, shared = set_by[node, param]
                text = str(exc).removeprefix(f"{node}.") if shared else str(exc)
                where = f" (the value {' and '.join(shared)} share)" if len(shared) > 1 else ""
                raise ScenarioError(f"--set {item!r}: {text}{where}") from None
    # Launcher-owned settings.
    if mode is not None:
        params["segway_sim"]["mode"] = mode
    sim_mode = params["segway_sim"].setdefault("mode", "lockstep")
    if sim_mode not in ("lockstep", "realtime"):
        msg = f"segway_sim.mode must be lockstep or realtime, got {sim_mode!r}"
        raise ScenarioError(msg)
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        msg = f"--duration must be a positive, finite number of simulated seconds, got {duration_s:g}"
        raise ScenarioError(msg)
    # A run's params.yaml has no fxts_launch section, and its plant's duration_s is the run's.
    own = params["segway_sim"].get("duration_s")
    duration = duration_s if duration_s is not None else launch.get("duration_s", own if own else 5.0)
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not duration > 0:
        msg = f"duration must be a positive number of simulated seconds, got {duration!r}"
        raise ScenarioError(msg)
    params["segway_sim"]["duration_s"] = float(duration)
    # Nothing a node sends before the recorder has matched it may depend on TRANSIENT_LOCAL alone
    # (a node killed early would take its history along): every stream waits for its readers, as
    # the graph names them (by name too for the plant's: the controller and planner read VOLATILE,
    # so one that matched after the first state would never see it, and an outside subscriber must
    # not be counted in its place). What the scenario or --set says itself is kept (a count at
    # least the graph's: a tool of your own may be waited for too).
    for node, gate in graph.start_gates().items():
        params.setdefault(node, {})  # a node of your own without a scenario section
        for key, value in gate.items():
            asked = params[node].get(key)
            if asked is None:
                params[node][key] = value
            elif isinstance(value, int) and isinstance(asked, int):
                params[node][key] = max(asked, value)
    # The plant publishes the state of every planning instant for the planner: the planner's T
    # unless the plant was given one (then the shared-value check holds them to the same).
    params["segway_sim"].setdefault("period_s", params["fxts_planner"].get("period_s", tables["fxts_planner"]["period_s"]))
    params["fxts_controller"]["lockstep"] = sim_mode == "lockstep"
    params["fxts_planner"]["lockstep"] = sim_mode == "lockstep"
    if ESTIMATOR.name in params:
        _share_with_estimator(params, tables, lockstep=sim_mode == "lockstep")
    if FRAMES.name in params and SENSOR.name in params:
        for name, (node, theirs) in FRAMES_SHARES.items():
            params[FRAMES.name].setdefault(name, params[node].get(theirs, tables[node][theirs]))
    scenario = Scenario(
        name=str(launch.get("name", Path(source).stem)),
        description=str(launch.get("description", "")),
        duration_s=float(duration),
        params=params,
        source=source,
        defaults=tables,
        graph=graph,
    )
    _check_numbers(scenario)
    return scenario


def _graph_of(doc: dict[str, Any], launch: dict[str, Any], source: str, graph: Graph) -> Graph:
    """``graph``, with the nodes the scenario asks for: the sensor and the estimator with
    ``fxts_launch.estimator: true``, the frames with ``fxts_launch.frames: true``, or with a section
    of theirs in a file with no such key (a run's params.yaml, which has no ``fxts_launch``, runs
    again with its graph)."""
    for key, names, extend in (("estimator", ESTIMATED, with_estimator), ("frames", (FRAMES.name,), with_frames)):
        wanted = launch.get(key, any(n in doc for n in names))
        if not isinstance(wanted, bool):
            msg = f"{LAUNCH_KEY}.{key} in {source!r} must be true or false, got {wanted!r}"
            raise ScenarioError(msg)
        if wanted and not any(n in graph for n in names):
            graph = extend(graph)
    return graph


FRAMES_SHARES = {"wheel_radius_m": (SENSOR.name, "wheel_radius_m")}
"""What the frames take from the sensor, when the run has one, unless the scenario sets it."""


ESTIMATOR_SHARES = {"dt": ("segway_sim", "dt"), "u_max": ("segway_sim", "u_max"), "period_s": ("fxts_planner", "period_s"),
                    "rate_hz": (SENSOR.name, "rate_hz"), "wheel_radius_m": (SENSOR.name, "wheel_radius_m"),
                    "measure_pitch": (SENSOR.name, "measure_pitch"), "x0": ("segway_sim", "x0")}
"""What the estimator takes from the other nodes unless the scenario sets it (and, but for its initial
estimate ``x0``, must then agree with): the plant's step and saturation, the planner's period, the
sensor's rate and measurement model."""


def _share_with_estimator(params: dict[str, dict[str, Any]], tables: dict[str, dict[str, Any]], *, lockstep: bool) -> None:
    est = params[ESTIMATOR.name]
    for name, (node, theirs) in ESTIMATOR_SHARES.items():
        value = params[node].get(theirs, tables[node][theirs])
        if name not in est:
            est[name] = copy.deepcopy(value)  # its own list: a shared one would be a YAML alias, which rcl refuses
        elif name != "x0" and est[name] != value:
            msg = (f"{ESTIMATOR.name}.{name} ({est[name]}) must equal {node}.{theirs} ({value}): the estimator "
                   "takes it from there when it is not set")
            raise ScenarioError(msg)
    est["lockstep"] = lockstep


def _check_numbers(s: Scenario) -> None:
    _get = s.value
    dt = _get("segway_sim", "dt")
    dt_ns = round(dt * NS_PER_S)
    if dt <= 0 or abs(dt_ns - dt * NS_PER_S) > 1e-3:
        msg = f"segway_sim.dt must be a positive whole number of nanoseconds, got {dt!r}"
        raise ScenarioError(msg)
    _check_shared(s)
    period = _get("fxts_planner", "period_s")
    if not (math.isfinite(period) and period > 0):
        msg = f"the period T (fxts_planner.period_s, fxts_controller.period_s) must be > 0 s, got {period}"
        raise ScenarioError(msg)
    if round(period * NS_PER_S) % dt_ns:
        msg = f"the period T = {period} s is not a multiple of segway_sim.dt = {dt} s"
        raise ScenarioError(msg)
    c, d = _get("fxts_planner", "c"), _get("fxts_planner", "d")
    if not 0 < c < d:
        msg = f"need 0 < c < d (radii of C and D), got c = {c}, d = {d}"
        raise ScenarioError(msg)
    x0 = _get("segway_sim", "x0")
    if len(x0) != 4 or not all(math.isfinite(v) for v in x0):
        msg = f"segway_sim.x0 must be 4 finite numbers [p, v, theta, omega], got {x0!r}"
        raise ScenarioError(msg)
    bounds = _get("fxts_planner", "x_t_bounds")
    if len(bounds) != 4 or not all(b > 0 for b in bounds):
        msg = f"fxts_planner.x_t_bounds must be 4 positive half-widths, got {bounds!r}"
        raise ScenarioError(msg)
    u_max, um_max = _get("segway_sim", "u_max"), _get("fxts_planner", "um_max")
    if not 0 < um_max <= u_max:
        msg = f"need 0 < fxts_planner.um_max <= segway_sim.u_max, got {um_max} and {u_max}"
        raise ScenarioError(msg)
    mode = _get("fxts_controller", "mode")
    if mode not in ("fxt", "exponential", "off"):
        msg = f"fxts_controller.mode must be fxt, exponential or off, got {mode!r}"
        raise ScenarioError(msg)
    outside = [j for j in range(4) if not abs(x0[j]) <= bounds[j]]
    if outside:
        names = ("p", "v", "theta", "omega")
        which = ", ".join(f"|{names[j]}| = {abs(x0[j]):g} > {bounds[j]:g}" for j in outside)
        msg = (f"segway_sim.x0 = {list(x0)} must lie in X_T (fxts_planner.x_t_bounds = {list(bounds)}): "
               f"{which}")
        raise ScenarioError(msg)
    _check_with_nodes(s)


def _check_shared(s: Scenario) -> None:
    """Every value of :data:`SHARED` the same on each node that holds it."""
    for name, nodes in SHARED.items():
        values = [s.value(n, name) for n in nodes]
        if any(v != values[0] for v in values[1:]):
            held = " and ".join(f"{n}.{name} ({v})" for n, v in zip(nodes, values, strict=True))
            rule = "must be the same T" if name == "period_s" else "must be equal"
            msg = f"{held} {rule}: --set {name}=VALUE sets it on {' and '.join(nodes)} at once"
            raise ScenarioError(msg)


def _validators(graph: Graph) -> dict[str, Any]:
    """Each node's own settings check (the one its set-parameters callback runs): ``settings_from``
    of its role's parameter module; the plant's is its settings' own (the module has no such call)."""
    from segway_sim.settings import PlantSettings  # noqa: PLC0415

    out: dict[str, Any] = {"segway_sim": PlantSettings.from_mapping}
    for role in graph.roles:
        check = getattr(importlib.import_module(role.parameters), "settings_from", None) if role.parameters else None
        if check is not None and role.name not in out:
            out[role.name] = check
    return out


def _check_with_nodes(s: Scenario) -> None:
    """Run every node's own validation on the values it will get, so a bad value (mu <= 1,
    k outside (0, 1), a negative timeout...) is refused before any process starts."""
    if SENSOR.name in s.params:
        from segway_sim.sensor import SensorSettings  # noqa: PLC0415

        values = {**s.defaults[SENSOR.name], **s.params[SENSOR.name]}
        try:
            SensorSettings.from_mapping(values).check_step(s.value("segway_sim", "dt"))
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    validators = _validators(s.graph)
    for node in validators:
        if node in s.params:
            check_node(node, {**s.defaults[node], **s.params[node]}, validators)


def check_node(node: str, values: dict[str, Any], validators: dict[str, Any] | None = None) -> None:
    """Run ``node``'s own settings check on ``values`` (its whole table); ScenarioError with one
    line naming the parameter, as the node itself would refuse it."""
    validate = (validators if validators is not None else _validators(SHIPPED)).get(node)
    if validate is None:
        return
    try:
        validate(values)
    except (ValueError, TypeError, KeyError) as exc:
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if node == "fxts_controller" and text.startswith("fxt."):
            text = f"{node}.{text[4:]}"  # FxtParams' own names are the controller's parameters
        msg = text if text.startswith(f"{node}.") else f"{node}: {text}"
        raise ScenarioError(msg) from None
