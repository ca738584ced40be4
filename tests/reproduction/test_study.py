"""``launch.py study FILE.yaml``: a grid x cases gives its table and figures; bad files are one line, exit 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

GRID = """\
name: tiny
description: two slack weights x two cases
cases:
  - {name: sc1, scenario: paper1, duration_s: 0.4}
  - {name: sc1 from p=0.5, scenario: paper1, duration_s: 0.4, x0: [0.5, 0.0, 0.05, 0.0],
     metrics: [max_dist_ratio, ratio_1T, theta_1T, outcome]}
grid:
  controller.w_delta: [1.0e-3, 1.0e-2]
"""


def _study(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), "study", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=180, check=False)


def test_a_grid_study_writes_its_table_and_figures(tmp_path: Path) -> None:
    from fxts_analysis.closed_loop import run_closed_loop
    from fxts_analysis.sweep import judge, loop_settings

    path = tmp_path / "tiny.yaml"
    path.write_text(GRID)
    out = tmp_path / "out"
    cp = _study(str(path), "--out", str(out), "--workers", "1", "--loop", "python")
    assert cp.returncode == 0, cp.stderr
    assert "2 parameter sets x 2 cases = 4 runs" in cp.stderr and "[study] 4 / 4 runs" in cp.stderr
    rows = list(csv.DictReader((out / "study.csv").open()))
    assert [(r["set"], r["case"]) for r in rows] == [
        ("controller.w_delta=0.001", "sc1"), ("controller.w_delta=0.001", "sc1 from p=0.5"),
        ("controller.w_delta=0.01", "sc1"), ("controller.w_delta=0.01", "sc1 from p=0.5")]
    # The table is the closed loop's own verdict (checked here for one run).
    v = judge(run_closed_loop(loop_settings("paper1", x0=(0.5, 0.0, 0.05, 0.0), duration_s=0.4,
                                            controller={"w_delta": 1e-2})))
    assert float(rows[3]["max_dist_ratio"]) == v.max_dist_ratio
    md = (out / "study.md").read_text().splitlines()
    assert md[4] == ("| set | sc1 max ratio | sc1 MPC infeasible at | sc1 x(T) in X_T & MPC at 1T | sc1 from p=0.5 max "
                     "ratio | sc1 from p=0.5 ratio at 1T | sc1 from p=0.5 theta(T) | sc1 from p=0.5 outcome |")
    assert md[7].startswith("| controller.w_delta=0.01 |") and f"| {v.max_dist_ratio:.3f} |" in md[7]
    runs = json.loads((out / "study.json").read_text())["runs"]
    assert len(runs) == 4 and all(len(r["ratios"]) == 2 for r in runs)
    for name in ("study.png", "study_periods.png"):
        assert (out / name).stat().st_size > 10_000


@pytest.mark.parametrize(("text", "expected"), [
    ("caes: []\n", "unknown key caes in"),
    ("cases: [{name: a, scenario: paper1}]\nsets: [{label: x, controller: {w_detla: 1}}]\n",
     "unknown key sets[0].controller.w_detla in"),
    ("cases: [{name: a, scenario: paper1, metrics: [max_ratio]}]\nsets: [{label: x}]\n", "unknown metric 'max_ratio'"),
    ("cases: [{name: a, scenario: paper1}]\ngrid: {controller.mu: [1.5]}\nsets: [{label: x}]\n", "not both"),
    ("cases: [{name: a, scenario: paper1}]\nsets: [{label: x, controller: {mu: 0.5}}]\n", "set 'x', case 'a'"),
    ("cases: [{name: a, scenario: paper9}]\nsets: [{label: x}]\n", "unknown scenario 'paper9'"),
    ("cases: [{name: a, scenario: paper1}]\ngrid: {controler.mu: [1.5]}\n", "unknown key grid.controler.mu"),
    ("cases: [{name: a}]\nsets: [{label: x}]\n", "needs a scenario"),
    ("cases: [{name: a, scenario: paper1}]\nsets: [{label: x, plant: {input_delay_s: 1.5e-4}}]\n",
     "segway_sim.input_delay_s must be a whole number of steps"),
])
def test_a_bad_study_file_is_one_line_and_exit_2(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    cp = _study(str(path), "--out", str(tmp_path / "out"))
    assert cp.returncode == 2, cp.stderr
    lines = cp.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_the_nearest_known_key_is_named(tmp_path: Path) -> None:
    from fxts_analysis.study import StudyError, load

    path = tmp_path / "bad.yaml"
    for text, known in (("caes: []\n", "cases"),
                        ("cases: [{name: a, scenario: paper1}]\nsets: [{label: x, controller: {w_detla: 1}}]\n",
                         "w_delta")):
        path.write_text(text)
        with pytest.raises(StudyError, match=rf"did you mean '{known}'\?"):
            load(path)


def test_the_shipped_sensitivity_study_is_valid() -> None:
    """docs/reproduction.md section 3 is regenerated from this file: every run's settings build."""
    from fxts_analysis.study import load

    study = load(ROOT / "studies" / "sensitivity.yaml")
    assert study.labels[0] == "defaults" and len(study.labels) == 21 and len(study.cases) == 2
    assert study.settings[("dt (plant & controller) 1e-3", "sc. 1")].plant.dt == 1e-3
    assert study.settings[("defaults", "sc. 2 (4 T)")].duration_s == 1.0



@pytest.mark.parametrize("n_cases", [1, 3])
def test_the_study_figures_titles_fit_and_clear_the_panels(tmp_path: Path, n_cases: int,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from fxts_analysis import study_plots  # noqa: PLC0415

    cases = [f"case {k}" for k in range(n_cases)]
    labels = ["defaults", "w_δ 1e-2"]
    results = {(label, case): {"max_dist_ratio": 1.4 + k, "first_mpc_infeasible_period": None,
                               "ratios": [0.5, 1.2, 1.4 + k], "infeasible_periods": []}
               for k, label in enumerate(labels) for case in cases}
    figures: list = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep each figure to measure it
    study_plots.plot_worst("a study with a long name", labels, cases, results, tmp_path / "w.png")
    study_plots.plot_periods("a study with a long name", labels, cases, results, tmp_path / "p.png")
    monkeypatch.undo()
    for fig in figures:
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        title = fig._suptitle.get_window_extent(renderer)
        width, height = fig.bbox.width, fig.bbox.height
        assert 0 <= title.x0 and title.x1 <= width and title.y1 <= height, (title, width, height)
        for ax in fig.get_axes():
            assert title.y0 >= ax.title.get_window_extent(renderer).y1 - 1, "the title overlaps a panel's"
        plt.close(fig)
