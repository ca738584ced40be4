"""The figures, report.md and ``launch.py compare`` on a synthetic MCAP: what they show, not only
that the files exist (no ROS graph)."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import LAUNCH, PY, ROOT  # noqa: E402
from fxts_msgs.msg import ControllerStatus, PlannerReference, SegwayState, VoltageCommand  # noqa: E402

from synthetic_bag import bag  # noqa: E402

from fxts_analysis import figure_pool, outputs, plot_data, plots, summary  # noqa: E402
from fxts_analysis.scenarios import Numbers  # noqa: E402
from fxts_ros.timebase import stamp_from_ns  # noqa: E402

# dt = 0.01 s, T = 0.1 s, 0.3 s: boundaries at steps 10, 20, 30.
NUM = Numbers(name="synthetic", controller_mode="fxt", period_s=0.1, dt_s=0.01, c=0.02, d=0.5,
              x_t_bounds=(10.0, 5.0, 0.3, 31.4), u_max=25.0, um_max=15.0, duration_s=0.3)
STEPS = 30
TARGETS = {0: (0.1, 0.0, 0.05, 0.0), 1: (0.2, 0.0, -0.05, 0.0), 2: (0.3, 0.0, 0.0, 0.0)}


def p_of(k: int) -> float:
    return 0.01 * k


def theta_of(k: int) -> float:
    return 0.05 * math.sin(k / 5.0)


def u_of(k: int) -> float:
    return 20.0 * math.sin(k / 4.0)


def h_of(k: int) -> float:
    return -1e-3 + 1e-4 * k


def _write(path: Path, *, theta_at_20: float | None = None) -> Path:
    """Plant states, commands (u, u_m = period index), statuses (h) and one plan per period."""
    with bag(path, (("/segway/state", "fxts_msgs/msg/SegwayState"),
                    ("/segway/voltage", "fxts_msgs/msg/VoltageCommand"),
                    ("/fxts/controller_status", "fxts_msgs/msg/ControllerStatus"),
                    ("/fxts/reference", "fxts_msgs/msg/PlannerReference"))) as add:
        for i, z in TARGETS.items():
            ref = PlannerReference(period=i, step=10 * i, feasible=True, z_target=list(z), u_m=float(i))
            ref.header.stamp = stamp_from_ns(i * 100_000_000)
            ref.header.frame_id = "base_link"
            add("/fxts/reference", ref)
        for k in range(STEPS + 1):
            stamp = stamp_from_ns(k * 10_000_000)
            i = min(k // 10, 2)
            theta = theta_at_20 if (k == 20 and theta_at_20 is not None) else theta_of(k)
            # At each boundary iT the state is its target z_i (the plan made at (i-1)T) exactly.
            if k in (10, 20, 30) and theta_at_20 is None:
                zp, _, zth, _ = TARGETS[k // 10 - 1]
                s = SegwayState(step=k, p=zp, theta=zth)
            else:
                s = SegwayState(step=k, p=p_of(k), theta=theta)
            s.header.stamp = stamp
            s.header.frame_id = "base_link"
            add("/segway/state", s)
            cmd = VoltageCommand(step=k, u=u_of(k), u_m=float(i))
            cmd.header = s.header
            add("/segway/voltage", cmd)
            st = ControllerStatus(step=k, h=h_of(k), qp_status=0)
            st.header = s.header
            add("/fxts/controller_status", st)
    return path


def _line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert found, (label, [ln.get_label() for ln in ax.get_lines()])
    return found[0]


def _shown(path: Path, **kw) -> plots.Shown:
    bag_path = _write(path, **kw)
    s = summary.summarize(bag_path, NUM, wall_time_s=3.0)
    return plots.Shown(plot_data.read(bag_path, s), NUM, s)


def test_fig2_shows_h_u_u_m_the_bounds_and_the_period_boundaries(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap")
    fig, (ax_h, ax_u) = plt.subplots(2, 1, figsize=(10, 7))
    plots.h_axis(ax_h, [shown])
    plots.u_axis(ax_u, [shown])
    h = _line(ax_h, "h_i")
    np.testing.assert_allclose(h.get_xdata(), [k * 0.01 for k in range(STEPS + 1)], atol=1e-12)
    np.testing.assert_allclose(h.get_ydata(), [h_of(k) for k in range(STEPS + 1)], rtol=1e-12)
    vertical = sorted(ln.get_xdata()[0] for ln in ax_h.get_lines() if ln.get_xdata()[0] == ln.get_xdata()[1]
                      and ln.get_label() != "h_i")
    assert vertical == pytest.approx([0.1, 0.2, 0.3])  # one dashed line per boundary iT
    assert any(list(ln.get_ydata()) == [0.0, 0.0] for ln in ax_h.get_lines())  # the h = 0 line
    assert "h_i" in ax_h.get_ylabel()
    u = _line(ax_u, "u")
    np.testing.assert_allclose(u.get_ydata(), [u_of(k) for k in range(STEPS + 1)], rtol=1e-12)
    um = _line(ax_u, "u_m (planner)")
    np.testing.assert_allclose(um.get_ydata(), [min(k // 10, 2) for k in range(STEPS + 1)])
    bounds = sorted(ln.get_ydata()[0] for ln in ax_u.get_lines() if list(ln.get_ydata()) in ([25.0, 25.0], [-25.0, -25.0]))
    assert bounds == [-25.0, 25.0]
    assert ax_u.get_xlabel() == "t [s]" and ax_u.get_ylabel() == "voltage [V]"
    plt.close(fig)


def test_the_h_axis_gives_h_above_0_only_its_room_and_its_tick_labels_do_not_overlap(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap")
    shown.data.h = np.linspace(-2.0, NUM.c**2 / 2, shown.data.h.size)  # h reaches its maximum, c²/2, and -2
    fig, ax = plt.subplots(figsize=(10, 3.5))
    plots.h_axis(ax, [shown])
    fig.canvas.draw()
    lo, hi = ax.get_ylim()
    assert hi == pytest.approx(NUM.c**2 / 2 * 1.05) and lo <= -2.0  # h never exceeds c²/2; the data fit
    to_px = ax.transData.transform
    height = to_px((0, hi))[1] - to_px((0, lo))[1]
    above = to_px((0, hi))[1] - to_px((0, 0.0))[1]
    assert above < 0.2 * height, (above, height)  # not half the panel for the band h in [0, c²/2]
    boxes = sorted((t.get_window_extent() for t in ax.get_yticklabels() if t.get_text()), key=lambda b: b.y0)
    assert len(boxes) >= 4
    assert all(a.y1 <= b.y0 for a, b in zip(boxes, boxes[1:])), [(b.y0, b.y1) for b in boxes]
    assert [t.get_text() for t in ax.get_yticklabels()][-2:] == ["0", "c²/2"]
    plt.close(fig)


def test_fig3_plane_shows_the_trajectory_the_box_and_the_circles_of_each_target(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap", theta_at_20=0.01)
    data = shown.data
    fig, ax = plt.subplots()
    plots.plane_axis(ax, [shown])
    traj = _line(ax, "x(t)")
    assert len(data.t) == STEPS + 1  # a short run is drawn whole
    np.testing.assert_allclose(traj.get_xdata(), data.x[:, 0])
    np.testing.assert_allclose(traj.get_ydata(), data.x[:, 2])
    (box,) = [p for p in ax.patches if p.get_label() == "X_T"]
    assert (box.get_x(), box.get_y(), box.get_width(), box.get_height()) == pytest.approx((-10.0, -0.3, 20.0, 0.6))
    # Targets z_1..z_3 (plans of periods 0..2) with circles of radius d and c around (p, theta).
    circles = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 120]
    assert len(circles) == 2 * len(TARGETS)
    expected = [(z[0], z[2], r) for z in TARGETS.values() for r in (NUM.d, NUM.c)]
    found = []
    for ln in circles:
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        found += [(zp, zth, r) for zp, zth, r in expected if np.allclose(np.hypot(x - zp, y - zth), r, atol=1e-12)]
    assert sorted(found) == sorted(expected)  # each target with its two circles, nothing else
    assert ax.get_xlabel() == "p [m]" and ax.get_ylabel() == "θ [rad]"
    plt.close(fig)


def test_the_deciding_period_is_the_first_that_fails_else_the_nearest_to_failing() -> None:
    def period(i: int, dist: float, in_xt: bool = True) -> dict:
        return {"i": i, "dist_to_target": dist, "within_c": dist <= 1.0, "x_in_XT": in_xt}

    assert plots.deciding_period({"periods": [period(1, 0.2), period(2, 1.5), period(3, 2.0)]}) == 2
    assert plots.deciding_period({"periods": [period(1, 0.2), period(2, 0.5, in_xt=False), period(3, 2.0)]}) == 2
    assert plots.deciding_period({"periods": [period(1, 0.2), period(2, 0.9), period(3, 0.4)]}) == 2
    assert plots.deciding_period({"periods": []}) is None


def test_the_zoom_frames_x_iT_against_C_i_and_magnifies_a_close_call_at_the_edge_of_X_T(tmp_path: Path) -> None:
    # x(0.2) at θ = 0.2995, 0.5 mrad inside X_T's 0.3 and 0.35 rad from z_2: period 2 decides.
    shown = _shown(tmp_path / "run.mcap", theta_at_20=0.2995)
    assert plots.deciding_period(shown.summary) == 2
    fig, ax = plt.subplots(figsize=(6, 6))
    plots.zoom_axis(ax, [shown], 2)
    x, z = shown.data.boundary[2], np.array(TARGETS[1])
    (lo_p, hi_p), (lo_th, hi_th) = ax.get_xlim(), ax.get_ylim()
    for p, th in ((x[0], x[2]), (z[0], z[2])):
        assert lo_p + NUM.c <= p <= hi_p - NUM.c and lo_th + NUM.c <= th <= hi_th - NUM.c
    assert hi_th - lo_th <= 2 * (abs(x[2] - z[2]) / 2 + 1.5 * NUM.c) + 1e-12  # framed, not the whole plane
    assert _line(ax, "x(2T)").get_ydata()[0] == pytest.approx(0.2995)
    (inset,) = ax.child_axes  # the close call at θ_max is magnified
    i_lo, i_hi = inset.get_ylim()
    assert i_lo < 0.2995 < 0.3 < i_hi and i_hi - i_lo < 0.01
    assert "θ_max = 0.3" in inset.get_title()
    # The legend and the numbers hang beside the frame, not over what it frames.
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    for beside in (ax.get_legend(), *ax.texts):
        assert beside.get_window_extent(renderer).x0 >= frame.x1, beside
    plt.close(fig)
    far = _shown(tmp_path / "far.mcap", theta_at_20=0.2)  # 0.1 rad inside: nothing to magnify
    fig, ax = plt.subplots()
    plots.zoom_axis(ax, [far], 2)
    assert ax.child_axes == []
    plt.close(fig)


def test_the_states_over_time_with_the_planning_instants_and_the_targets(tmp_path: Path) -> None:
    from fxts_analysis.plots_states import states_figure

    shown = _shown(tmp_path / "run.mcap")
    fig = states_figure([shown], "synthetic")
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["p [m]", "ṗ [m/s]", "θ [rad]", "θ̇ [rad/s]"]
    t = np.arange(STEPS + 1) * 0.01
    for j, ax in enumerate(axes):
        traj = _line(ax, "x(t)")
        np.testing.assert_allclose(traj.get_xdata(), t, atol=1e-12)
        np.testing.assert_allclose(traj.get_ydata(), shown.data.x[:, j])
        at = _line(ax, "x(iT)")
        np.testing.assert_allclose(at.get_xdata(), [0.1, 0.2, 0.3])
        np.testing.assert_allclose(at.get_ydata(), shown.data.x[[10, 20, 30], j])
        np.testing.assert_allclose(_line(ax, "z_i (target)").get_ydata(), [z[j] for z in TARGETS.values()])
    plt.close(fig)


def test_the_return_condition_per_period_is_the_verdicts_own_ratio_against_1(tmp_path: Path) -> None:
    from fxts_analysis.plots_states import periods_axis

    shown = _shown(tmp_path / "run.mcap", theta_at_20=0.2)
    fig, ax = plt.subplots()
    periods_axis(ax, [shown])
    bars = sorted(ax.patches, key=lambda b: b.get_x())
    expected = [p["dist_to_target"] / NUM.c for p in shown.summary["periods"]]
    assert [b.get_height() for b in bars] == pytest.approx(expected)
    assert expected[1] > 1  # period 2 ends 0.25 rad from its target
    assert any(list(ln.get_ydata()) == [1.0, 1.0] for ln in ax.get_lines())  # the line 1
    assert ax.get_ylabel() == "‖x(iT) − z_i‖ / c"
    plt.close(fig)


def test_a_runs_five_figures_drawn_side_by_side_are_the_ones_drawn_in_turn(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap")
    head = plot_data.figure_head(NUM, shown.data, shown.summary)
    assert tuple(plots.FIGURES) == plot_data.FIGURE_FILES
    for workers in (1, 2):
        (tmp_path / str(workers)).mkdir()
    serial, pooled = (
        figure_pool.run([(outputs.FIGURE_DRAWER, (name, shown, head, tmp_path / str(w) / name))
                         for name in plot_data.FIGURE_FILES], workers=w) for w in (1, 2))
    assert [f.name for f in pooled] == ["fig2.png", "fig3.png", "states.png", "periods.png", "guarantee.png"]
    for one, other in zip(serial, pooled):
        assert one.read_bytes() == other.read_bytes(), other  # the workers draw what this process draws
        head = other.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        assert width > 800 and height > 400, (other, width, height)


def test_a_figure_that_fails_in_a_worker_fails_the_call(tmp_path: Path) -> None:
    with pytest.raises(KeyError, match="nope.png"):
        figure_pool.run([(outputs.FIGURE_DRAWER, ("nope.png", None, "", tmp_path / "x.png"))] * 2, workers=2)


@pytest.mark.parametrize("value", ["0", "-1", "two"])
def test_a_bad_figure_workers_setting_is_named(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv(figure_pool.ENV, value)
    with pytest.raises(ValueError, match=f"{figure_pool.ENV} must be a whole number >= 1, got '{value}'"):
        figure_pool.default_workers()


def test_a_bad_figure_workers_setting_is_refused_before_a_run_starts(tmp_path: Path) -> None:
    """Not after the run, where the figures' failure cost the run its summary."""
    env = {**os.environ, figure_pool.ENV: "abc"}
    line = f"{figure_pool.ENV} must be a whole number >= 1, got 'abc'\n"
    cp = subprocess.run([PY, str(LAUNCH), "run", "--scenario", "paper1", "--out", str(tmp_path / "r")], cwd=ROOT,
                        env=env, capture_output=True, text=True, timeout=120)
    assert cp.returncode == 2 and cp.stderr == f"launch.py: {line}" and not (tmp_path / "r").exists(), cp.stderr
    cp = subprocess.run([PY, str(LAUNCH), "report", str(tmp_path)], cwd=ROOT, env=env, capture_output=True,
                        text=True, timeout=120)
    assert cp.returncode == 2 and cp.stderr == f"launch.py report: {line}", cp.stderr


@pytest.mark.parametrize(("theta_at_20", "verdict"), [(None, "periodically safe"), (0.2, "NOT periodically safe")])
def test_report_states_the_verdict_and_one_row_per_period(tmp_path: Path, theta_at_20, verdict: str) -> None:
    from fxts_analysis.report import write_report

    s = summary.summarize(_write(tmp_path / "run.mcap", theta_at_20=theta_at_20), NUM, wall_time_s=3.0)
    report = write_report(tmp_path, s, [tmp_path / "fig2.png"]).read_text()
    lines = report.splitlines()
    assert lines[0] == "# Run report: synthetic (fxt, lockstep)"
    assert lines[2].startswith(f"**Verdict: {verdict}**")
    ratio = s["max_dist_ratio"]
    assert f"max ‖x(iT) − z_i‖ / c = {ratio:.3g}" in lines[2]
    assert f"max |u| = {s['max_abs_u']:.4g} V (bound 25 V)" in lines[2]
    assert "left the safe set X: no, MPC feasible at every period." in lines[2]
    assert "- mode: lockstep (the plant waits for each command" in report
    assert "- controller statuses: solved 31" in report
    rows = [ln for ln in lines if ln.startswith("| ") and ln[2].isdigit()]
    assert [r.split("|")[1].strip() for r in rows] == ["1", "2", "3"]
    assert {r.split("|")[5].strip() for r in rows} <= {"yes", "no"}
    if theta_at_20 is not None:  # x(0.2) is 0.25 rad from z_2 = (0.2, -0.05) in theta, and p is off by 0
        dist = math.hypot(p_of(20) - 0.2, 0.2 - (-0.05))
        assert rows[1].split("|")[3].strip() == f"{dist:.3g}"
        assert rows[1].split("|")[4].strip() == f"{dist / NUM.c:.3g}"
    assert "![fig2](fig2.png)" in lines
    for python in ("None", "True", "False", "{", "}"):  # values are written for people
        assert python not in report, (python, report)
    assert "Warning" not in report  # every command had a plan


def test_report_flags_commands_sent_before_the_first_plan(tmp_path: Path) -> None:
    from fxts_analysis.report import write_report

    s = summary.summarize(_write(tmp_path / "run.mcap"), NUM, wall_time_s=3.0)
    s.update(commands_without_reference=12, without_reference_until_s=0.11,
             controller_status_counts={"no_reference": 12, "solved": 19}, mode="realtime")
    report = write_report(tmp_path, s, []).read_text()
    assert report.splitlines()[0] == "# Run report: synthetic (fxt, realtime)"
    assert ("> **Warning:** 12 of 31 commands (39%) were sent with u = 0 because no plan had arrived yet "
            "(controller status `no_reference`, up to t = 0.11 s)") in report
    assert "- controller statuses: no reference 12, solved 19" in report


def _run_dir(path: Path, mode: str, theta_at_20: float | None) -> Path:
    path.mkdir()
    bag = _write(path / "run.mcap", theta_at_20=theta_at_20)
    numbers = Numbers(**{**NUM.__dict__, "controller_mode": mode})
    (path / "summary.json").write_text(json.dumps(summary.summarize(bag, numbers, wall_time_s=3.0)))
    return path


def test_compare_overlays_the_runs_on_shared_axes_with_their_verdicts(tmp_path: Path, monkeypatch) -> None:
    dirs = [_run_dir(tmp_path / "fxt", "fxt", None), _run_dir(tmp_path / "exp", "exponential", 0.2)]
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    path = plots.compare(dirs, tmp_path / "out")
    assert path == tmp_path / "out" / "compare.png" and path.is_file()
    (fig,) = figures
    axes = [ax for ax in fig.get_axes() if ax not in {c for a in fig.get_axes() for c in a.child_axes}]
    assert len(axes) == 5  # p-theta plane, zoom, h, ratio per period, u: each run on each
    for kind in ("x(t)", "h_i", "u"):
        holders = [ax for ax in axes if {f"{kind} fxt (fxt)", f"{kind} exponential (exp)"}
                   <= {ln.get_label() for ln in ax.get_lines()}]
        assert len(holders) == 1, kind  # both runs on one axis
    ratio_axis = next(ax for ax in axes if ax.get_ylabel() == "‖x(iT) − z_i‖ / c")
    assert len(ratio_axis.patches) == 6  # three periods of each run
    title = fig._suptitle.get_text()
    assert title == ("fxt (fxt): periodically safe, MPC feasible at every period; "
                     "exponential (exp): NOT periodically safe, MPC feasible at every period")
    assert "zoom on period 2" in [ax.get_title().lower()[:16] for ax in axes][1]


def test_launch_compare_command_line(tmp_path: Path) -> None:
    dirs = [_run_dir(tmp_path / "a", "fxt", None), _run_dir(tmp_path / "b", "exponential", 0.2)]
    cp = subprocess.run([PY, str(LAUNCH), "compare", *map(str, dirs), "--out", str(tmp_path / "cmp")], cwd=ROOT,
                        capture_output=True, text=True, timeout=120)
    assert cp.returncode == 0, cp.stderr
    assert cp.stdout.strip() == f"[launch] comparison: {tmp_path / 'cmp' / 'compare.png'}"
    assert (tmp_path / "cmp" / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "empty").mkdir()
    cp = subprocess.run([PY, str(LAUNCH), "compare", str(dirs[0]), str(tmp_path / "empty")], cwd=ROOT,
                        capture_output=True, text=True, timeout=120)
    assert cp.returncode == 2 and cp.stderr.startswith("launch.py: no summary.json in ") and "empty" in cp.stderr


def _zoom_roles_summary(ratios: list[float], in_xt: list[bool] | None = None) -> dict:
    in_xt = in_xt or [True] * len(ratios)
    return {"periods": [{"i": k + 1, "dist_to_target": r * NUM.c, "within_c": r <= 1.0, "x_in_XT": ok}
                        for k, (r, ok) in enumerate(zip(ratios, in_xt))]}


def test_the_zoom_shows_the_worst_period_and_the_deciding_one_when_it_is_another() -> None:
    # Period 1 fails first (1.10 c), period 3 is the worst (1.40 c): two panels, each saying why.
    assert plots.zoom_roles(_zoom_roles_summary([1.10, 0.9, 1.40])) == [(3, "worst"), (1, "deciding")]
    assert plots.zoom_roles(_zoom_roles_summary([0.5, 0.9, 0.4])) == [(2, "both")]  # none fails: the worst decides
    assert plots.zoom_roles(_zoom_roles_summary([0.5, 0.9, 0.4], [True, True, False])) == [(2, "worst"), (3, "deciding")]
    assert plots.zoom_roles({"periods": []}) == []


def test_fig3_zooms_on_both_periods_with_every_line_labelled(tmp_path: Path) -> None:
    # x(0.2) 0.25 rad from z_2 fails and is the worst; make period 1 fail first and less.
    shown = _shown(tmp_path / "run.mcap", theta_at_20=0.2)
    p1 = shown.summary["periods"][0]
    p1.update(dist_to_target=1.1 * NUM.c, within_c=False)
    shown = plots.Shown(plot_data.read(tmp_path / "run.mcap", shown.summary), NUM, shown.summary)
    fig3 = plots.fig3(shown, plot_data.figure_head(NUM, shown.data, shown.summary))
    zooms = [ax for ax in fig3.get_axes() if ax.get_title().startswith("Zoom")]
    assert [ax.get_title().split("\n")[0] for ax in zooms] == [
        "Zoom on period 2 (the worst period: largest ‖x(iT) − z_i‖/c)",
        "Zoom on period 1 (decides the verdict: the first period to end outside C_i or X_T)"]
    for ax in zooms:
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert labels and all(not lab.startswith("_") for lab in labels), labels
        legend = {t.get_text() for t in ax.get_legend().get_texts()}
        assert set(labels) <= legend, (set(labels) - legend)
    period2 = _line(zooms[0], "x(t), t in [1T, 2.1T]")  # the period's own trajectory, at every step
    np.testing.assert_allclose(period2.get_xdata(), [p_of(k) if k != 20 else 0.2 for k in range(10, 22)])


def test_the_envelope_keeps_every_columns_extremes_and_the_window_every_step() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(2_000_000) * 1e-4
    y = np.cumsum(rng.normal(size=(t.size, 2)), axis=0)
    env = plot_data.Envelope(t[-1], buckets=500)
    for lo in range(0, t.size, 300_000):  # in pieces, as a bag is read
        env.add(t[lo:lo + 300_000], y[lo:lo + 300_000])
    tk, yk = env.result()
    assert len(tk) <= 500 * 6 and np.all(np.diff(tk) >= 0)
    b_full = np.clip((t / t[-1] * 500).astype(int), 0, 499)
    b_kept = np.clip((tk / t[-1] * 500).astype(int), 0, 499)
    for j in range(2):
        np.testing.assert_array_equal(np.maximum.reduceat(y[:, j], np.flatnonzero(np.r_[True, np.diff(b_full) > 0])),
                                      np.maximum.reduceat(yk[:, j], np.flatnonzero(np.r_[True, np.diff(b_kept) > 0])))
        np.testing.assert_array_equal(np.minimum.reduceat(y[:, j], np.flatnonzero(np.r_[True, np.diff(b_full) > 0])),
                                      np.minimum.reduceat(yk[:, j], np.flatnonzero(np.r_[True, np.diff(b_kept) > 0])))
    assert tk[0] == t[0] and tk[-1] == t[-1]  # first and last points kept
    short = plot_data.Envelope(1.0, buckets=500)
    short.add(np.linspace(0, 1, 100), np.arange(100.0))
    assert len(short.result()[0]) == 100  # fewer points than buckets: all of them


def test_fig2s_band_colours_each_period_by_its_class(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap", theta_at_20=0.2)
    classes = [p["guarantee"] for p in shown.summary["periods"]]
    fig, ax = plt.subplots()
    plots.class_band(ax, [shown])
    spans = sorted(ax.patches, key=lambda p: p.get_x()) if ax.patches else []
    polys = [c for c in ax.collections] + spans
    assert len(polys) == 3
    colours = [matplotlib.colors.to_hex(p.get_facecolor()) for p in polys]
    assert colours == [matplotlib.colors.to_hex(plots.CLASS_COLOURS[c]) for c in classes]
    assert {t.get_text().split(" (")[0] for t in ax.get_legend().get_texts()} == set(plots.CLASS_COLOURS)
    plt.close(fig)


def test_a_run_with_no_completed_period_says_so_on_its_per_period_figures(tmp_path: Path) -> None:
    shown = _shown(tmp_path / "run.mcap")
    shown.summary["periods"] = [dict(shown.summary["periods"][0], dist_to_target=None, guarantee=None)]
    for make in (plots.periods_figure, plots.FIGURES["guarantee.png"]):
        fig = make(shown, "head")
        texts = [t.get_text() for ax in fig.get_axes() for t in ax.texts]
        assert "no completed period: the run ended before its first planning instant T" in texts, make
        plt.close(fig)
