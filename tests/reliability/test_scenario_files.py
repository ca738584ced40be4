"""Bad scenario and study files: broken YAML named with its line and column, a file that is not
text (a bag, an image, another encoding) named with what it is, each in one line."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from rel_support import LAUNCH, PY, ROOT

from fxts_analysis import scenarios, study

BROKEN = [
    # (text, where the parser stops, words of the problem)
    ("segway_sim:\n  ros__parameters:\n    dt: 0.001\n   x0: [1, 2]\n", "line 4, column 4", "expected <block end>"),
    ("segway_sim:\n  ros__parameters: {dt: 0.001\n", "line 3, column 1", "expected ',' or '}'"),
    ("fxts_controller:\n\tros__parameters: {}\n", "line 2, column 1", "cannot start any token"),
]


@pytest.mark.parametrize(("text", "where", "problem"), BROKEN, ids=["indent", "unclosed", "tab"])
def test_broken_yaml_is_named_with_its_file_line_and_column(tmp_path: Path, text: str, where: str,
                                                            problem: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(scenarios.ScenarioError) as exc:
        scenarios.load(str(f))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"scenario file {str(f)!r}, {where}: not valid YAML: "), msg
    assert problem in msg, msg
    s = tmp_path / "study.yaml"
    s.write_text(text)
    with pytest.raises(study.StudyError) as exc:
        study.load(s)
    assert str(exc.value).startswith(f"study file {str(s)!r}, {where}: not valid YAML"), str(exc.value)


@pytest.mark.parametrize(("name", "data", "what"), [
    ("run.mcap", b"\x89MCAP0\r\n" + bytes(range(256)), "(it looks like an MCAP bag)"),
    ("fig2.png", b"\x89PNG\r\n\x1a\n" + bytes(64), "(it looks like a PNG image)"),
    ("latin1.yaml", "segway_sim: {ros__parameters: {x0: [0, 0, 0, 0]}}  # \xe9t\xe9\n".encode("latin-1"),
     "(it is not UTF-8 text: byte 0xe9 at position 53)"),
    ("nul.yaml", b"segway_sim:\x00\n", "(it is binary data: a NUL byte at position 11)"),
])
def test_a_file_that_is_not_text_is_named_with_what_it_is(tmp_path: Path, name: str, data: bytes, what: str) -> None:
    f = tmp_path / name
    f.write_bytes(data)
    with pytest.raises(scenarios.ScenarioError) as exc:
        scenarios.load(str(f))
    assert str(exc.value) == f"{f} is not a YAML scenario file {what}"
    with pytest.raises(study.StudyError) as exc:
        study.load(f)
    assert str(exc.value) == f"{f} is not a YAML study file {what}"


def test_a_run_directory_given_as_scenario_points_at_its_params(tmp_path: Path) -> None:
    (tmp_path / "params.yaml").write_text("segway_sim: {ros__parameters: {}}\n")
    with pytest.raises(scenarios.ScenarioError, match="is a directory .*the scenario it ran is .*params.yaml"):
        scenarios.load(str(tmp_path))


def test_the_launcher_says_it_in_one_line(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    bag.write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    cp = subprocess.run([PY, str(LAUNCH), "run", "--scenario", str(bag), "--out", str(tmp_path / "o")], cwd=ROOT,
                        capture_output=True, text=True, timeout=60)
    assert cp.returncode == 2, cp.stderr
    assert cp.stderr == f"launch.py: {bag} is not a YAML scenario file (it looks like an MCAP bag)\n"
