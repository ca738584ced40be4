"""Declare ROS parameters with descriptions from one table, and validate them as a whole.

Each node lists its parameters once as :class:`Param` rows; :func:`declare` declares them with
descriptors (description, read-only flag, numeric range) and returns their values. Run-time
changes go through one set-parameters callback that rebuilds the node's settings and refuses the
change when ``validate`` raises, so a bad value never reaches the mathematics.

In a managed node (:mod:`fxts_ros.managed`) a ``read_only`` row is a *configure-time* parameter:
it may change while the node is unconfigured (``configure`` reads it) and is refused, with the
reason, in any other state.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from fxts_ros.numbers import as_number, finite_or_error, is_number
from fxts_ros.param_table import Param, configure_time_names

__all__ = ["CONFIGURE_TIME", "Param", "configure_time_names", "declare", "install_validator", "typed_override"]


CONFIGURE_TIME = "read at configure: may change only while the node is unconfigured"


def _descriptor(p: Param, *, managed: bool) -> ParameterDescriptor:
    d = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only and not managed)
    if managed and p.read_only:
        d.additional_constraints = CONFIGURE_TIME
    if p.min_value is not None and p.max_value is not None:
        if isinstance(p.default, bool):
            pass
        elif isinstance(p.default, int):
            d.integer_range = [IntegerRange(from_value=int(p.min_value), to_value=int(p.max_value), step=0)]
        elif isinstance(p.default, float):
            d.floating_point_range = [
                FloatingPointRange(from_value=float(p.min_value), to_value=float(p.max_value), step=0.0)
            ]
    return d


def declare(node: Node, table: Sequence[Param], *, managed: bool = False) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node``; return ``{name: value}``.

    ``managed``: ``node`` is a lifecycle node; its ``read_only`` rows are configure-time ones.

    Raises ValueError naming the parameter when an override is out of range or of the wrong type.
    """
    values: dict[str, Any] = {}
    overrides = getattr(node, "_parameter_overrides", None)  # rclpy's {name: Parameter} of -p and files
    for p in table:
        if isinstance(overrides, dict) and p.name in overrides:
            overrides[p.name] = typed_override(node.get_name(), p, overrides[p.name])
        try:
            initial = Parameter.Type[p.type.upper()] if p.default is None and p.type is not None else p.default
            param = node.declare_parameter(p.name, initial, _descriptor(p, managed=managed))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            # rclpy rejects out-of-range or mistyped overrides before any validate() sees them;
            # raise them as configuration errors so the container reports one line and exits 2.
            msg = f"{node.get_name()}.{p.name}: {exc}"
            raise ValueError(msg) from exc
        values[p.name] = _plain(param.value)
    return values


def typed_override(node_name: str, p: Param, given: Parameter) -> Parameter:
    """``given`` (an override from ``-p`` or a parameter file) as the type ``p`` declares.

    rcl hands ``-p dt:=1e-4`` over as it parsed it; a number written as text, or an integer where
    a double is declared, becomes the double it means, as in a scenario file
    (:mod:`fxts_ros.numbers`). Raises ValueError, naming the parameter, for a text that is no
    number where one is declared and for a non-finite double.
    """
    where = f"{node_name}.{p.name}"
    value = given.value
    if isinstance(p.default, bool) or p.default is None:
        return given
    if isinstance(p.default, float):
        number = as_number(value)
        if number is None:
            msg = f"{where} must be a number, got {value!r}"
            raise ValueError(msg)
        return Parameter(p.name, Parameter.Type.DOUBLE, finite_or_error(where, float(number)))
    if isinstance(p.default, str) and is_number(value):
        return Parameter(p.name, Parameter.Type.STRING, str(value))  # e.g. exp_rate_rule: 10.57
    if isinstance(p.default, (list, tuple)) and p.default and all(isinstance(x, float) for x in p.default):
        items = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else None
        numbers = None if items is None else [as_number(x) for x in items]
        if numbers is None or any(x is None for x in numbers):
            msg = f"{where} must be a list of numbers, got {_plain(value)!r}"
            raise ValueError(msg)
        for x in numbers:
            finite_or_error(where, float(x))  # type: ignore[arg-type]
        return Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in numbers])  # type: ignore[arg-type]
    return given


def _plain(value: Any) -> Any:
    # Array parameters come back as array.array or numpy arrays; the settings want lists.
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def install_validator(
    node: Node,
    current: Mapping[str, Any],
    validate: Callable[[dict[str, Any]], object],
    on_change: Callable[[object], None] | None = None,
    *,
    configure_time: Collection[str] = (),
    refuse: Callable[[list[str]], str | None] | None = None,
    checked: Callable[[], bool] | None = None,
) -> Callable[[], dict[str, Any]]:
    """Validate run-time parameter changes with ``validate(values) -> settings`` (raises ValueError).

    The callback keeps its own copy of ``current`` (updated on every accepted change) and calls
    ``on_change(settings)`` to apply the new settings; a refused change leaves both untouched.
    ``refuse(names)``: for a change of the ``configure_time`` parameters ``names``, the reason to
    refuse it now, or None (a managed node's state decides). ``checked()`` False: accept without
    validating or applying (an unconfigured node: its ``configure`` validates them all). Returns a
    function giving the current values (what ``configure`` reads).
    """
    values = dict(current)

    def callback(params: list[Parameter]) -> SetParametersResult:
        if refuse is not None:
            reason = refuse([p.name for p in params if p.name in configure_time])
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        proposed = dict(values)
        for p in params:
            proposed[p.name] = _plain(p.value)
        if checked is not None and not checked():
            values.update((k, v) for k, v in proposed.items() if k in values)
            return SetParametersResult(successful=True)
        try:
            settings = validate(proposed)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        values.update(proposed)
        if on_change is not None:
            on_change(settings)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
    return lambda: dict(values)
