"""Two runs on one ROS domain under different namespaces record only their own messages.

Both run at the same time on the same domain id (``--domain-id D --namespace /r1`` and ``/r2``),
from different initial states. Each bag holds its own namespace's topics, and on the shared
topics (``/clock``, ``/diagnostics``, ``/rosout``, ``/parameter_events``) only messages of its
own nodes: exactly one ``/clock`` per step, diagnostics and logs named under its namespace.
"""

from __future__ import annotations

import json
import subprocess

import pytest
from conftest import LAUNCH, PY
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from fxts_ros.domain import reserve_domain_id

DURATION = "0.3"
STEPS = 3000
X0 = {"/r1": "[-1.0, 0.0, 0.1, 0.3]", "/r2": "[-0.5, 0.0, 0.05, 0.0]"}


def _decoded(path):  # noqa: ANN001, ANN202
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            yield channel.topic, msg


@pytest.fixture
def shared_domain_id():  # noqa: ANN201
    """A free id, held the way a namespaced run holds it (shared): the two runs can join it, no
    run in the root namespace can take it meanwhile."""
    with reserve_domain_id() as free:
        pass
    with reserve_domain_id(free, namespace="/the_test_holding_it"):
        yield free


def test_two_namespaced_runs_on_one_domain_record_only_their_own(procs, shared_domain_id, tmp_path) -> None:
    domain_id = shared_domain_id
    started = {}
    for ns, x0 in X0.items():
        out = tmp_path / ns.strip("/")
        started[ns] = (out, procs.start(
            [PY, LAUNCH, "run", "--scenario", "paper1", "--out", out, "--duration", DURATION, "--no-plots",
             "--quiet", "--domain-id", domain_id, "--namespace", ns, "--set", f"segway_sim.x0={x0}"],
            domain_id=domain_id))
    first_states = {}
    for ns, (out, proc) in started.items():
        try:
            stdout, stderr = proc.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        assert proc.returncode == 0, stdout + stderr
        summary = json.loads((out / "summary.json").read_text())
        assert summary["namespace"] == ns
        assert summary["messages_missing"] == {} and summary["steps"] == STEPS
        other = next(n for n in X0 if n != ns)
        recorded = summary["messages_recorded"]
        assert not [t for t in recorded if t.startswith(other + "/")], recorded
        assert recorded[f"{ns}/segway/state"] == STEPS + 1
        assert recorded["/clock"] == STEPS + 1  # the other plant's clock is not in this bag
        for topic, msg in _decoded(out / "run.mcap"):
            if topic == "/diagnostics":
                assert all(st.name.startswith(ns + "/") for st in msg.status), [st.name for st in msg.status]
            elif topic == "/rosout":
                assert msg.name.startswith(ns.strip("/") + "."), msg.name
            elif topic == "/parameter_events":
                assert msg.node.startswith(ns + "/"), msg.node
            elif topic == f"{ns}/segway/state" and msg.step == 0:
                first_states[ns] = (msg.p, msg.theta)
    assert first_states == {"/r1": (-1.0, 0.1), "/r2": (-0.5, 0.05)}
