"""summary.py on a synthetic MCAP written in the recorder's convention (no ROS graph)."""

from __future__ import annotations

from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand
from synthetic_bag import bag

from fxts_analysis import report, summary
from fxts_bringup.run_outputs import verdict_line
from fxts_analysis.scenarios import Numbers
from fxts_ros.timebase import stamp_from_ns

NUM = Numbers(name="synthetic", controller_mode="fxt", period_s=0.2, dt_s=0.1, c=0.01, d=0.5,
              x_t_bounds=(10.0, 5.0, 0.3, 31.4), u_max=25.0, um_max=15.0, duration_s=0.6)


def _write(path: Path, *, u_peak: float, theta_at_04: float, foreign: bool = False, plant_wall_s: float | None = None,
           no_reference_steps: int = 0, plant: dict[str, str] | None = None) -> None:
    """Three periods of dt = 0.1 s. ``foreign``: an outside publisher adds two states (one with a
    step the plant also sends, one with another frame) and three commands of another frame.
    ``plant_wall_s``: the plant's final diagnostics say its loop took that long; with
    ``no_reference_steps`` the controller's statuses say the first steps had no plan yet."""
    with bag(path, (("/segway/state", "fxts_msgs/msg/SegwayState"),
                    ("/segway/voltage", "fxts_msgs/msg/VoltageCommand"),
                    ("/fxts/reference", "fxts_msgs/msg/PlannerReference"),
                    ("/fxts/controller_status", "fxts_msgs/msg/ControllerStatus"),
                    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"))) as add:
        for period in range(3):  # plans at 0, 0.2, 0.4 with targets at (period+1) * 0.001 in p
            ref = PlannerReference(period=period, feasible=period != 2, status=0 if period != 2 else 2)
            ref.z_target = [0.001 * (period + 1), 0.0, 0.0, 0.0]
            ref.header.stamp = stamp_from_ns(period * 200_000_000)
            add("/fxts/reference", ref)
        for k in range(7):  # dt = 0.1 s: boundaries at k = 2, 4, 6
            s = SegwayState(step=k, p=0.001 * (k // 2) + (0.005 if k == 4 else 0.0))
            s.theta = theta_at_04 if k == 4 else 0.0
            s.header.stamp = stamp_from_ns(k * 100_000_000)
            add("/segway/state", s)
            add("/segway/voltage", VoltageCommand(step=k, u=u_peak if k == 3 else 1.0))
            # The controller's report of the same command (the verdict's u).
            status = ControllerStatus(step=k, u=u_peak if k == 3 else 1.0, h=-1e-6,
                                      qp_status=ControllerStatus.QP_NO_REFERENCE if k < no_reference_steps
                                      else ControllerStatus.QP_SOLVED)
            status.header.stamp = s.header.stamp
            add("/fxts/controller_status", status)
        if foreign:
            intruder = SegwayState(step=3, p=5.0)  # the plant's frame, a step already recorded
            intruder.header.frame_id = "base_link"
            add("/segway/state", intruder)
            other = SegwayState(step=100, theta=2.0)
            other.header.frame_id = "injector"
            add("/segway/state", other)
            for k in range(3):
                cmd = VoltageCommand(step=k, u=99.0)
                cmd.header.frame_id = "injector"
                add("/segway/voltage", cmd)
        values = [KeyValue(key="published:segway/state", value="7"), KeyValue(key="published:/diagnostics", value="1")]
        if plant_wall_s is not None:
            values += [KeyValue(key="wall_s", value=str(plant_wall_s)), KeyValue(key="steps", value="6")]
        values += [KeyValue(key=k, value=v) for k, v in (plant or {}).items()]
        add("/diagnostics", DiagnosticArray(status=[DiagnosticStatus(name="/segway_sim", values=values)]))


def test_periods_targets_and_verdict(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag, u_peak=3.0, theta_at_04=0.0)
    s = summary.summarize(bag, NUM, wall_time_s=2.0)
    assert [p["i"] for p in s["periods"]] == [1, 2, 3]
    # x(0.4) = p 0.002 + 0.005 against z_2 = 0.002: dist 0.005 <= c
    assert [p["dist_to_target"] for p in s["periods"]] == pytest.approx([0.0, 0.005, 0.0], abs=1e-12)
    assert [p["mpc_feasible"] for p in s["periods"]] == [True, False, None]
    assert s["first_mpc_infeasible_period"] == 2
    assert s["periodic_safety"] is True
    assert s["max_dist_ratio"] == pytest.approx(0.5)
    assert s["messages_recorded"]["/segway/state"] == 7
    assert s["messages_published"] == {"/diagnostics": 1, "/segway/state": 7}
    assert s["messages_missing"] == {}
    assert s["steps"] == 6 and s["sim_time_s"] == pytest.approx(0.6)


def test_input_bound_and_safe_set_violations(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag, u_peak=25.5, theta_at_04=0.9)  # theta 0.6 beyond X_T's 0.3 > d = 0.5
    s = summary.summarize(bag, NUM)
    assert s["max_abs_u"] == 25.5 and s["input_bound_met"] is False
    assert s["left_safe_set"] is True and s["left_target_set_periods"] == [3]
    assert s["periods"][1]["x_in_XT"] is False
    assert s["periodic_safety"] is False


def test_a_run_without_a_completed_period_gets_no_verdict(tmp_path: Path) -> None:
    bag = tmp_path / "short.mcap"
    _write(bag, u_peak=1.0, theta_at_04=0.0)
    short = Numbers(**{**NUM.__dict__, "period_s": 10.0})  # no boundary after t = 0 in 0.6 s
    s = summary.summarize(bag, short)
    # Neither safe nor unsafe: no period was completed (it was called "NOT periodically safe").
    assert s["periods"] == [] and s["periodic_safety"] is None
    assert verdict_line({**s, "partial": False}).startswith(
        "verdict: none (no completed period: the run is shorter than one period T);")
    assert report.verdict_text(None, partial=False) == "no verdict (no completed period)"


def test_a_non_finite_command_is_no_evidence_of_bounded_input(tmp_path: Path) -> None:
    bag = tmp_path / "nan.mcap"
    _write(bag, u_peak=float("nan"), theta_at_04=0.0)
    s = summary.summarize(bag, NUM)
    assert s["max_abs_u"] is None  # NaN became None ...
    assert s["input_bound_met"] is False and s["periodic_safety"] is False  # ... and fails the verdict
    assert s["bad_input"]["bad_commands_published"] == 1
    import json

    json.dumps(s, allow_nan=False)  # raises on NaN or Infinity
    assert summary.json_safe({"a": [float("inf"), 1.0], "b": float("nan")}) == {"a": [None, 1.0], "b": None}


def test_outside_messages_are_counted_and_kept_out_of_the_verdict(tmp_path: Path) -> None:
    bag = tmp_path / "foreign.mcap"
    _write(bag, u_peak=3.0, theta_at_04=0.0, foreign=True)
    s = summary.summarize(bag, NUM, wall_time_s=2.0)
    # 7 plant states reported and 9 recorded on the topic; no node reported the commands.
    assert s["messages_recorded"]["/segway/state"] == 9
    assert s["messages_extra"] == {"/segway/state": 2}
    assert s["messages_missing"] == {}
    b = s["bad_input"]
    assert b["foreign_states_recorded"] == 2 and b["foreign_commands_recorded"] == 3
    # The verdict is the one of the plant's own trajectory and the controller's own commands.
    assert s["max_abs_u"] == 3.0 and s["input_bound_met"] is True
    assert s["steps"] == 6 and s["periodic_safety"] is True
    assert s["max_dist_ratio"] == pytest.approx(0.5)


def test_the_real_time_factor_is_the_loops_as_the_plant_reports_it_and_the_whole_runs_beside_it(
        tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag, u_peak=1.0, theta_at_04=0.0, plant_wall_s=0.5)
    s = summary.summarize(bag, NUM, wall_time_s=2.0)
    # The plant's loop: 0.6 s simulated in 0.5 s (what its log says); the run: in 2 s with start-up.
    assert s["real_time_factor"] == pytest.approx(0.6 / 0.5) == s["loop_real_time_factor"]
    assert s["run_real_time_factor"] == pytest.approx(0.6 / 2.0)
    assert summary.summarize(bag, NUM, wall_time_s=0.15)["run_real_time_factor"] == pytest.approx(0.6 / 0.15)
    assert summary.summarize(bag, NUM)["run_real_time_factor"] is None  # no wall time given
    _write(bag, u_peak=1.0, theta_at_04=0.0)  # a plant without final diagnostics (killed): no loop speed
    assert summary.summarize(bag, NUM, wall_time_s=2.0)["real_time_factor"] is None


def test_commands_sent_before_the_first_plan_are_counted(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag, u_peak=1.0, theta_at_04=0.0, no_reference_steps=3)
    s = summary.summarize(bag, NUM)
    assert s["commands_without_reference"] == 3 and s["without_reference_until_s"] == pytest.approx(0.2)
    assert s["controller_status_counts"] == {"no_reference": 3, "solved": 4}
    _write(bag, u_peak=1.0, theta_at_04=0.0)
    assert summary.summarize(bag, NUM)["commands_without_reference"] == 0


def test_a_realtime_run_says_whether_it_kept_the_wall_clock(tmp_path: Path) -> None:
    from dataclasses import replace

    from fxts_analysis.report import mode_text

    realtime = replace(NUM, mode="realtime")
    bag = tmp_path / "run.mcap"
    _write(bag, u_peak=1.0, theta_at_04=0.0, plant={"lag_s": "0.0421", "max_lag_s": "0.25", "missed_steps": "1234",
                                                    "missed_commands": "5"})
    wc = summary.summarize(bag, realtime)["wall_clock"]
    assert wc == {"lag_at_end_s": 0.0421, "max_lag_s": 0.25, "missed_steps": 1234, "missed_commands": 5,
                  "kept_wall_clock": False}
    assert "**not kept**" in mode_text("realtime", wc) and "1,234 steps taken after their period" in mode_text(
        "realtime", wc)
    _write(bag, u_peak=1.0, theta_at_04=0.0, plant={"lag_s": "0.00002", "max_lag_s": "0.00009", "missed_steps": "0",
                                                    "missed_commands": "0"})
    wc = summary.summarize(bag, realtime)["wall_clock"]
    assert wc["kept_wall_clock"] is True and "kept the wall clock" in mode_text("realtime", wc)
    assert summary.summarize(bag, NUM)["wall_clock"] is None  # lockstep: simulated time only
