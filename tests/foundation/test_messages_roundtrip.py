"""Every fxts message type crosses two processes on an isolated domain and comes back equal."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

PEER = Path(__file__).with_name("roundtrip_peer.py")
TYPES = ["SegwayState", "VoltageCommand", "PlannerReference", "ControllerStatus", "RecorderStatus"]


@pytest.mark.parametrize("type_name", TYPES)
def test_message_round_trip(processes, type_name: str) -> None:
    echo = processes.start(sys.executable, PEER, "echo", type_name, "30")
    drive = processes.start(sys.executable, PEER, "drive", type_name, "20")
    out, _ = drive.communicate(timeout=40)
    echo.kill()
    result = json.loads(out.strip().splitlines()[-1])
    assert result == {"sent": 20, "received": 20, "equal": 20}, out
