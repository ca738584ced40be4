"""Reading the YAML files users give (scenarios, studies): one line for every way they go wrong.

A file that is not text is named with what it looks like (``run.mcap is not a YAML scenario file
(it looks like an MCAP bag)``), broken YAML with its line and column, and numbers are read in
every form people write (:func:`fxts_ros.numbers.load_yaml`: ``1e-4`` is a number).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from fxts_ros.filekind import looks_like
from fxts_ros.numbers import load_yaml

__all__ = ["read_yaml"]


def _yaml_error(exc: yaml.YAMLError, where: str) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    if mark is None:
        return f"{where} is not valid YAML: {problem}"
    context, context_mark = getattr(exc, "context", None), getattr(exc, "context_mark", None)
    also = f" ({context} at line {context_mark.line + 1})" if context and context_mark is not None else ""
    return f"{where}, line {mark.line + 1}, column {mark.column + 1}: not valid YAML: {problem}{also}"


def read_yaml(path: Path, kind: str, error: type[Exception] = ValueError) -> Any:
    """The document in ``path``, a ``kind`` file (``scenario``, ``study``); raises ``error`` with one
    line when it cannot be read, is not text or is not valid YAML."""
    where = f"{kind} file {str(path)!r}"
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        hint = (f" (a run directory: the scenario it ran is {path / 'params.yaml'})"
                if (path / "params.yaml").is_file() else "")
        msg = f"{where} is a directory{hint}"
        raise error(msg) from None
    except OSError as exc:
        msg = f"cannot read the {kind} file {str(path)!r}: {exc.strerror or exc}"
        raise error(msg) from None
    what = looks_like(data)
    if what is not None:
        name = "it looks like " + what if not what.startswith(("not ", "binary")) else "it is " + what
        msg = f"{path} is not a YAML {kind} file ({name})"
        raise error(msg)
    try:
        return load_yaml(data.decode("utf-8"))
    except yaml.YAMLError as exc:
        raise error(_yaml_error(exc, where)) from None
