"""The figures, report.md and ``launch.py compare`` on a synthetic MCAP: what they show, not only
that the files exist (no ROS graph)."""

from __future__ import annotations

import json
import math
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

from fxts_bringup import plots, summary  # noqa: E402
from fxts_bringup.scenarios import Numbers  # noqa: E402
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


def test_fig2_shows_h_u_u_m_the_bounds_and_the_period_boundaries(tmp_path: Path) -> None:
    run = summary.load_run(_write(tmp_path / "run.mcap"))
    fig, (ax_h, ax_u) = plt.subplots(2, 1)
    plots.fig2(run, NUM, ax_h, ax_u)
    h = _line(ax_h, "h_i")
    np.testing.assert_allclose(h.get_xdata(), [k * 0.01 for k in range(STEPS + 1)], atol=1e-12)
    np.testing.assert_allclose(h.get_ydata(), [h_of(k) for k in range(STEPS + 1)], rtol=1e-12)
    vertical = sorted(ln.get_xdata()[0] for ln in ax_h.get_lines() if ln.get_xdata()[0] == ln.get_xdata()[1]
                      and ln.get_label() != "h_i")
    assert vertical == pytest.approx([0.1, 0.2, 0.3])  # one dashed line per boundary iT
    assert any(list(ln.get_ydata()) == [0.0, 0.0] for ln in ax_h.get_lines())  # the h = 0 line
    assert "h_i" in ax_h.get_ylabel()
    u = _line(ax_u, "u total")
    np.testing.assert_allclose(u.get_ydata(), [u_of(k) for k in range(STEPS + 1)], rtol=1e-12)
    um = _line(ax_u, "u_m (planner)")
    np.testing.assert_allclose(um.get_ydata(), [min(k // 10, 2) for k in range(STEPS + 1)])
    bounds = sorted(ln.get_ydata()[0] for ln in ax_u.get_lines() if list(ln.get_ydata()) in ([25.0, 25.0], [-25.0, -25.0]))
    assert bounds == [-25.0, 25.0]
    assert ax_u.get_xlabel() == "t [s]" and ax_u.get_ylabel() == "voltage [V]"
    plt.close(fig)


def test_fig3_plane_shows_the_trajectory_the_box_and_the_circles_of_each_target(tmp_path: Path) -> None:
    run = summary.load_run(_write(tmp_path / "run.mcap", theta_at_20=0.01))
    fig, ax = plt.subplots()
    plots.fig3_plane(run, NUM, ax)
    traj = _line(ax, "x(t)")
    np.testing.assert_allclose(traj.get_xdata(), run.x[:, 0])
    np.testing.assert_allclose(traj.get_ydata(), run.x[:, 2])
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


def test_run_plots_write_two_figures(tmp_path: Path) -> None:
    run = summary.load_run(_write(tmp_path / "run.mcap"))
    files = plots.run_plots(run, NUM, tmp_path)
    assert [f.name for f in files] == ["fig2.png", "fig3.png"]
    for f in files:
        head = f.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        assert width > 800 and height > 500, (f, width, height)


@pytest.mark.parametrize(("theta_at_20", "verdict"), [(None, "periodically safe"), (0.2, "NOT periodically safe")])
def test_report_states_the_verdict_and_one_row_per_period(tmp_path: Path, theta_at_20, verdict: str) -> None:
    s = summary.summarize(_write(tmp_path / "run.mcap", theta_at_20=theta_at_20), NUM, wall_time_s=3.0)
    report = plots.write_report(tmp_path, s, [tmp_path / "fig2.png"]).read_text()
    lines = report.splitlines()
    assert lines[0] == "# Run report: synthetic (fxt)"
    assert lines[2].startswith(f"**Verdict: {verdict}**")
    ratio = s["max_dist_ratio"]
    assert f"max ‖x(iT) − z_i‖ / c = {ratio:.3g}" in lines[2]
    assert f"max |u| = {round(s['max_abs_u'], 4)} V (bound 25.0 V)" in lines[2]
    rows = [ln for ln in lines if ln.startswith("| ") and ln[2].isdigit()]
    assert [r.split("|")[1].strip() for r in rows] == ["1", "2", "3"]
    if theta_at_20 is not None:  # x(0.2) is 0.25 rad from z_2 = (0.2, -0.05) in theta, and p is off by 0
        dist = math.hypot(p_of(20) - 0.2, 0.2 - (-0.05))
        assert rows[1].split("|")[3].strip() == f"{dist:.3g}"
        assert rows[1].split("|")[4].strip() == f"{dist / NUM.c:.3g}"
    assert "![fig2](fig2.png)" in lines


def _run_dir(path: Path, mode: str, theta_at_20: float | None) -> Path:
    path.mkdir()
    bag = _write(path / "run.mcap", theta_at_20=theta_at_20)
    numbers = Numbers(**{**NUM.__dict__, "controller_mode": mode})
    (path / "summary.json").write_text(json.dumps(summary.summarize(bag, numbers, wall_time_s=3.0)))
    return path


def test_compare_puts_each_run_in_a_column_with_its_verdict(tmp_path: Path, monkeypatch) -> None:
    dirs = [_run_dir(tmp_path / "fxt", "fxt", None), _run_dir(tmp_path / "exp", "exponential", 0.2)]
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    path = plots.compare(dirs, tmp_path / "out")
    assert path == tmp_path / "out" / "compare.png" and path.is_file()
    (fig,) = figures
    axes = fig.get_axes()
    assert len(axes) == 6  # three rows (p-theta, h, u) by two runs
    titles = sorted(ax.get_title() for ax in axes if ax.get_title().startswith(("fxt:", "exp:")))
    assert titles == ["exp: exponential: NOT periodically safe, first infeasible MPC period None",
                      "fxt: fxt: periodically safe, first infeasible MPC period None"]
    labels = {ln.get_label() for ax in axes for ln in ax.get_lines()}
    assert {"h_i fxt", "h_i exponential", "u total fxt", "u total exponential"} <= labels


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
