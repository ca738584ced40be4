"""A node is added to the graph with one entry of its table, and runs composed and isolated.

The monitor (``h_monitor.HMonitor``) is not in the repository's graph: the test adds its
:class:`fxts_ros.graph.Role` to :data:`fxts_ros.graph.GRAPH` and hands the extended graph to the
launcher, which starts, wires, records and stops it like the others, without any other change.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from h_monitor import H_TOPIC, ROLE
from mcap_ros2.reader import read_ros2_messages

from fxts_bringup import launcher
from fxts_bringup.run_options import Options
from fxts_ros.graph import GRAPH

HERE = Path(__file__).resolve().parent


@pytest.fixture
def importable(monkeypatch: pytest.MonkeyPatch) -> None:
    """The monitor's module on the children's PYTHONPATH (a package of your own would be installed)."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))


@pytest.mark.parametrize("isolated", [False, True], ids=["composed", "isolated"])
def test_a_node_added_through_the_table_runs_and_is_recorded(importable, tmp_path: Path, isolated: bool) -> None:  # noqa: ANN001
    graph = GRAPH.with_role(ROLE)
    assert graph.names[-1] == "fxts_h_monitor" and "fxts_h_monitor" not in GRAPH
    opts = Options(scenario="paper1", out=tmp_path, overrides=[], duration_s=0.2, plots=False, quiet=True,
                   isolated=isolated, graph=graph)
    assert launcher.run(opts) == 0
    h: list[float] = []
    status_h: list[float] = []
    for m in read_ros2_messages(str(tmp_path / "run.mcap"), topics=[f"/{H_TOPIC}", "/fxts/controller_status"]):
        (h if m.channel.topic == f"/{H_TOPIC}" else status_h).append(m.ros_msg.data if m.channel.topic == f"/{H_TOPIC}"
                                                                     else m.ros_msg.h)
    assert len(status_h) == 2001  # every state of 0.2 s at 10 kHz answered, the last one included
    assert len(h) == len(status_h)
    assert all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(h, status_h))
