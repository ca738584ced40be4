"""Where the workspace is installed: ament prefixes and node executables, without sourcing.

On the PyPI path the venv itself is the merged install prefix (tools/setup.sh), and nothing sets
``AMENT_PREFIX_PATH``; in the docker image ``install/setup.bash`` sets it. Both work here.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def ament_prefixes() -> list[Path]:
    """The ament prefixes in lookup order (``AMENT_PREFIX_PATH``, else this Python's prefix)."""
    raw = os.environ.get("AMENT_PREFIX_PATH", "")
    prefixes = [Path(p) for p in raw.split(os.pathsep) if p]
    if Path(sys.prefix) not in prefixes:
        prefixes.append(Path(sys.prefix))
    return prefixes


def ament_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: ours) with ``AMENT_PREFIX_PATH`` naming every prefix."""
    out = dict(os.environ if env is None else env)
    out["AMENT_PREFIX_PATH"] = os.pathsep.join(str(p) for p in ament_prefixes())
    return out


def node_executable(package: str, executable: str | None = None) -> Path:
    """The installed entry point ``<prefix>/lib/<package>/<executable>`` (ROS 2 layout)."""
    name = executable or package
    for prefix in ament_prefixes():
        path = prefix / "lib" / package / name
        if path.is_file():
            return path
    msg = f"executable {name!r} of package {package!r} not found; run 'make setup'"
    raise FileNotFoundError(msg)


