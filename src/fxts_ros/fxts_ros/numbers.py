"""Numbers as people write them, read the same way everywhere (ROS-free).

PyYAML follows YAML 1.1, where a float needs a dot: ``1e-4``, ``-1e-4`` and ``1E3`` are read as
strings, though the README, the paper and every ROS 2 parameter file write them so (rcl's own
parser reads them as doubles). Every place fxts reads a number goes through here: ``--set``
values, scenario files and study files (:func:`load_yaml`), and the nodes' parameters when
``--ros-args -p NAME:=VALUE`` hands them over as text (:func:`as_number`).

The forms taken: integers, decimals with or without digits before or after the dot (``.5``,
``5.``), an exponent with or without a sign or a dot (``1e-4``, ``1E3``, ``2.5e+3``), with an
optional sign, and YAML's ``.inf``, ``-.inf``, ``.nan`` (named as non-finite where a finite
number is needed: :func:`finite_or_error`).
"""

from __future__ import annotations

import math
import re
from typing import Any

import yaml

__all__ = ["NumberLoader", "as_number", "finite_or_error", "is_number", "load_yaml", "number_text"]

_FLOAT = re.compile(r"""^(?:
     [-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?        # 1.5, 5., 1.5e-3
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?               # .5, .5e-3
    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+                     # 1e-4, 1E3 (no dot: a string in YAML 1.1)
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN)
)$""", re.X)
_PLAIN_NUMBER = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$")


class NumberLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-4``, ``-1e-4`` and ``1E3`` as floats."""


# The resolvers are per first character; a copy keeps yaml.SafeLoader itself unchanged.
NumberLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:float"]
    for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
NumberLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def _construct_float(loader: yaml.SafeLoader, node: yaml.Node) -> float:
    text = str(loader.construct_scalar(node)).replace("_", "")  # type: ignore[arg-type]
    lowered = text.lower()
    if lowered in (".inf", "+.inf"):
        return math.inf
    if lowered == "-.inf":
        return -math.inf
    if lowered == ".nan":
        return math.nan
    return float(text)


NumberLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, numbers in every form of :mod:`this module <fxts_ros.numbers>` read as numbers."""
    return yaml.load(text, Loader=NumberLoader)  # noqa: S506 - a SafeLoader subclass


def is_number(value: Any) -> bool:
    """An int or a float, not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def as_number(value: Any) -> float | int | None:
    """``value`` as a number: itself when it is one, the number a text such as ``"1e-4"``,
    ``" -2.5E3 "``, ``".5"``, ``"nan"`` or ``".inf"`` writes, else None (bools are no numbers)."""
    if is_number(value):
        return value
    if not isinstance(value, str):
        return None
    text = value.strip()
    lowered = text.lower()
    if lowered in (".inf", "+.inf", "inf", "+inf", "infinity"):
        return math.inf
    if lowered in ("-.inf", "-inf", "-infinity"):
        return -math.inf
    if lowered in (".nan", "nan"):
        return math.nan
    if not _PLAIN_NUMBER.match(text):
        return None
    digits = text.replace("_", "")
    if re.fullmatch(r"[-+]?[0-9]+", digits):
        return int(digits)
    return float(digits)


def number_text(value: float) -> str:
    """A non-finite float as people read it (``nan``, ``inf``, ``-inf``), anything else by ``repr``."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return repr(value)


def finite_or_error(name: str, value: float) -> float:
    """``value`` when finite; else ValueError ``NAME must be finite, got nan``."""
    if not math.isfinite(value):
        msg = f"{name} must be finite, got {number_text(value)}"
        raise ValueError(msg)
    return value
