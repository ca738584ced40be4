"""Bad input from outside the graph: no node crashes, no bad voltage is ever published, the
problem is named in status and diagnostics, and the summary counts it (docs/reliability.md)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest
from rel_support import HERE, PY, LauncherRun, bad_commands, bag_messages, free_domain_id, last_json

from fxts_bringup.processes import ros_env
from fxts_ros.workspace import node_executable

BAD_INPUT, STALE = 4, 3
MODE_FXT, MODE_EXPONENTIAL = 0, 1


def test_lone_controller_answers_bad_states_safely_ignores_out_of_sequence_and_validates_parameters(
    processes, tmp_path: Path
) -> None:
    ctl = processes.start(node_executable("fxts_controller"), "--ros-args", "-p", "autostart:=true", "-p", "reference_timeout_s:=30.0")
    plant = processes.start(node_executable("segway_sim"), "--ros-args", "-p", "autostart:=true", "-r", "__ns:=/p",
                            "-p", "expected_subscribers:=0", "-p", "command_timeout_s:=60.0")
    out = tmp_path / "probe.json"
    probe = processes.start(PY, HERE / "probe_nodes.py", "--out", out)
    assert probe.wait(timeout=60) == 0, probe.stdout.read()
    r = json.loads(out.read_text())
    assert ctl.poll() is None and plant.poll() is None, "a node crashed"

    answered = {c["frame"]: c for c in r["cmds"]}
    # Every command finite and within u_max; non-finite and huge states -> BAD_INPUT, u = clip(u_m).
    assert all(math.isfinite(c["u"]) and abs(c["u"]) <= 25.0 for c in r["cmds"]), r["cmds"]
    by_step = {s["step"]: s for s in r["statuses"]}
    assert set(answered) == {"valid", "nan", "inf", "huge", "after_mode"}, answered  # nothing else was answered
    assert [c["step"] for c in r["cmds"]] == [0, 1, 2, 3, 4, 5]
    for step, label in ((1, "nan"), (2, "inf"), (3, "huge")):
        assert by_step[step]["qp_status"] == BAD_INPUT, (label, by_step[step])
        assert answered[label]["u"] == 0.0, label  # the plan of period 0 has u_m = 0
    assert by_step[4]["qp_status"] not in (BAD_INPUT, STALE)
    # duplicate, old step, jump ahead, stamp backwards: 4 ignored; 3 bad, 1 older and a second
    # plan for the held period: 5 references rejected. The plan in use stays the first of period 1.
    assert int(r["diag"]["ignored_states"]) == 4
    assert int(r["diag"]["rejected_references"]) == 5
    assert int(r["diag"]["status_bad_input"]) == 3
    assert "ignored_states 4" in r["diag_message"] and "rejected_references 5" in r["diag_message"]
    assert by_step[5]["period"] == 1 and by_step[5]["u_m"] == 0.5
    # The accepted mode change took effect on the next state (the status names the mode in use).
    assert {by_step[k]["mode"] for k in range(5)} == {MODE_FXT} and by_step[5]["mode"] == MODE_EXPONENTIAL
    assert by_step[5]["qp_status"] not in (BAD_INPUT, STALE)

    ctl_params = {(p["name"], p["value"]): p for p in r["params"]["fxts_controller"]}
    refused = [("mode", "'bogus'"), ("w_delta", "-1.0"), ("c", "0.7"), ("reference_timeout_s", "1.0")]
    for key in refused:
        assert not ctl_params[key]["successful"], key
        assert ctl_params[key]["reason"], key
    assert "mode" in ctl_params[("mode", "'bogus'")]["reason"]
    # c is read at configure: refused while the node is active, with the reason.
    assert "configured" in ctl_params[("c", "0.7")]["reason"] and "active" in ctl_params[("c", "0.7")]["reason"]
    assert ctl_params[("mode", "'exponential'")]["successful"]
    sim = {(p["name"], p["value"]): p for p in r["params"]["segway_sim"]}
    assert not sim[("command_timeout_s", "-1.0")]["successful"]
    assert "command_timeout_s" in sim[("command_timeout_s", "-1.0")]["reason"]
    assert not sim[("u_max", "nan")]["successful"]
    assert not sim[("x0", "[5.0, 0.0, 0.0, 0.0]")]["successful"]
    assert sim[("command_timeout_s", "30.0")]["successful"]


# composition -> (launcher options, simulated seconds, the injector's last trigger step)
INJECTED = {
    # The composed graph runs at about real time, so its run is longer for the injector (a Python
    # process that reads the newest states and lags by milliseconds) to trigger while it goes; the
    # plant also waits for the injector's subscription (a third reader of the state, beside the
    # controller and the recorder).
    "composed": (["--set", "segway_sim.expected_subscribers=3"], 3.0, 25_000),
    # The isolated graph runs at about 0.15 real time: 0.25 s are enough.
    "isolated": (["--isolated"], 0.25, 2_000),
}


@pytest.fixture(scope="module", params=list(INJECTED))
def injected_run(request, tmp_path_factory) -> tuple[LauncherRun, int, dict]:
    """A paper1 run with the injector joined on its domain, in each composition; the injector
    triggers every 250 steps up to a step well before the end, so what it sends arrives while
    the graph runs."""
    options, duration, last_trigger = INJECTED[request.param]
    out = tmp_path_factory.mktemp(f"bad_input_{request.param}")
    domain = free_domain_id()
    run = LauncherRun(out, "--duration", str(duration), "--domain-id", str(domain), "--quiet", *options)
    inj = subprocess.Popen([PY, str(HERE / "injector.py"), "250", "90", str(last_trigger)], env=ros_env(domain),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        code = run.wait(120)
        inj.send_signal(2)
        sent = last_json(inj.communicate(timeout=20)[0])
    finally:
        run.kill()
        if inj.poll() is None:
            inj.kill()
    run.steps = round(duration / 1e-4)  # type: ignore[attr-defined]
    return run, code, sent


def test_outside_publisher_never_causes_a_bad_command_and_is_counted(injected_run) -> None:
    run, code, sent = injected_run
    assert code == 0, f"{run.stdout}\n{run.stderr}"
    assert sent["states"] > 0 and sent["references"] > 0 and sent["commands"] > 0, sent
    bag = run.out / "run.mcap"
    graph, foreign, bad = bad_commands(bag)
    assert bad == []
    assert foreign == sent["commands"]
    s = run.summary()
    assert graph == s["messages_published"]["/segway/voltage"]
    b = s["bad_input"]
    assert b["bad_commands_published"] == 0 and b["controller_output_guard"] == 0
    # Under load the injector can lag so far behind that its last triggers reach the graph after
    # the controller stopped, and DDS delivers to each reader on its own: isolated, the recorder
    # can have a burst seconds before the controller does (24 injected states reached the recorder
    # before the controller's final diagnostics, 16 were counted by it, once at load 4). What the
    # recorder had a second before the controller's end had reached the controller too, but for
    # one trigger's worth (4 states, 4 references, sent in one burst) still queued.
    t_final = max(lt for _topic, lt, m in bag_messages(bag, ["/diagnostics"])
                  if any(st.name == "/fxts_controller" and any(kv.key == "final" for kv in st.values)
                         for st in m.status))

    def injected_before(t_ns: int) -> dict[str, int]:
        return {topic: sum(m.header.frame_id == "injector" and lt < t_ns for _t, lt, m in bag_messages(bag, [topic]))
                for topic in ("/segway/state", "/fxts/reference")}

    before, settled = injected_before(t_final), injected_before(t_final - 1_000_000_000)
    assert before["/segway/state"] > 0 and before["/fxts/reference"] > 0, before
    assert settled["/segway/state"] - 4 <= b["controller_ignored_states"] <= sent["states"]
    assert settled["/fxts/reference"] - 4 <= b["controller_rejected_references"] <= sent["references"]
    # 5 commands per trigger (2 non-finite, 3 wrong step), each rejected when the plant reads it.
    # What reached the plant a second before it stopped is what the recorder had received by then,
    # less at most one trigger still queued (the same argument as above).
    t_plant = max(lt for _topic, lt, m in bag_messages(bag, ["/diagnostics"])
                  if any(st.name == "/segway_sim" and any(kv.key == "final" for kv in st.values) for st in m.status))
    injected = [(lt, m.u) for _t, lt, m in bag_messages(bag, ["/segway/voltage"]) if m.header.frame_id == "injector"]
    assert any(lt < t_plant and not math.isfinite(u) for lt, u in injected), injected
    assert any(lt < t_plant and math.isfinite(u) for lt, u in injected), injected
    cmds_before = [u for lt, u in injected if lt < t_plant - 1_000_000_000]
    nonfinite = sum(not math.isfinite(u) for u in cmds_before)
    wrong_step = len(cmds_before) - nonfinite
    n = sent["commands"] // 5
    assert nonfinite - 2 <= b["plant_rejected_nonfinite"] <= 2 * n
    assert wrong_step - 3 <= b["plant_rejected_wrong_step"] <= 3 * n
    assert b["foreign_states_recorded"] == sent["states"]
    # The plant's own trajectory is intact: every step once, nothing of the graph lost.
    assert s["steps"] == run.steps and s["messages_missing"] == {}
    assert s["aborted"] is None
    # The diagnostics name the problem.
    msgs: dict[str, list[str]] = {}
    for _t, _lt, m in bag_messages(bag, ["/diagnostics"]):
        for st in m.status:
            msgs.setdefault(st.name, []).append(st.message)
    final = msgs["/fxts_controller"][-1]
    assert f"ignored_states {b['controller_ignored_states']}" in final
    assert f"rejected_references {b['controller_rejected_references']}" in final
    # While the injector and the plant both publish, the status names the second publisher.
    assert any("2 publishers on segway/state" in m for m in msgs["/fxts_controller"])
    assert "rejected commands" in msgs["/segway_sim"][-1]
