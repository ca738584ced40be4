"""Declare ROS parameters with descriptions from one table, and validate them as a whole.

Each node lists its parameters once as :class:`Param` rows; :func:`declare` declares them with
descriptors (description, read-only flag, numeric range) and returns their values. Run-time
changes go through one set-parameters callback that rebuilds the node's settings and refuses the
change when ``validate`` raises, so a bad value never reaches the mathematics.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default, description (with unit), and whether it may change live."""

    name: str
    default: Any
    description: str
    read_only: bool = True
    min_value: float | None = None
    max_value: float | None = None
    type: Parameter.Type | None = None
    """For a parameter with no default (``default`` None): its type, e.g. STRING_ARRAY."""


def _descriptor(p: Param) -> ParameterDescriptor:
    d = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only)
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


def declare(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node``; return ``{name: value}``.

    Raises ValueError naming the parameter when an override is out of range or of the wrong type.
    """
    values: dict[str, Any] = {}
    for p in table:
        try:
            initial = p.type if p.default is None and p.type is not None else p.default
            param = node.declare_parameter(p.name, initial, _descriptor(p))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            # rclpy rejects out-of-range or mistyped overrides before any validate() sees them;
            # raise them as configuration errors so the container reports one line and exits 2.
            msg = f"{node.get_name()}.{p.name}: {exc}"
            raise ValueError(msg) from exc
        values[p.name] = _plain(param.value)
    return values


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
) -> None:
    """Validate run-time parameter changes with ``validate(values) -> settings`` (raises ValueError).

    The callback keeps its own copy of ``current`` (updated on every accepted change) and calls
    ``on_change(settings)`` to apply the new settings; a refused change leaves both untouched.
    """
    values = dict(current)

    def callback(params: list[Parameter]) -> SetParametersResult:
        proposed = dict(values)
        for p in params:
            proposed[p.name] = _plain(p.value)
        try:
            settings = validate(proposed)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        values.update(proposed)
        if on_change is not None:
            on_change(settings)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
