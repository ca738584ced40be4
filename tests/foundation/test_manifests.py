"""The package manifests parse with catkin_pkg and declare what the ROS tooling needs."""

from __future__ import annotations

from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGES = sorted(p.parent.name for p in SRC.glob("*/package.xml"))


def test_the_design_card_packages_exist() -> None:
    assert {"fxts_msgs", "segway_sim", "fxts_controller", "fxts_planner"} <= set(PACKAGES)


@pytest.mark.parametrize("name", PACKAGES)
def test_manifest_parses(name: str) -> None:
    pkg = parse_package(SRC / name / "package.xml")
    pkg.validate()
    assert pkg.name == name
    assert pkg.package_format == 3
    assert pkg.maintainers and pkg.licenses
    build_type = pkg.get_build_type()
    if build_type == "ament_python":
        assert (SRC / name / "setup.py").is_file()
        assert (SRC / name / "setup.cfg").is_file()
        assert (SRC / name / "resource" / name).is_file()
        # Every Python package runs on rclpy but the analysis and the kernels, which import no ROS
        # (their contracts are in .importlinter).
        assert ("rclpy" in {d.name for d in pkg.exec_depends}) == (name not in {"fxts_analysis", "fxts_kernels"})
    else:
        assert build_type == "ament_cmake"
        assert (SRC / name / "CMakeLists.txt").is_file()


@pytest.mark.parametrize("name", [p for p in PACKAGES if p != "fxts_msgs"])
def test_workspace_imports_are_declared(name: str) -> None:
    """Every workspace package a Python package imports is one of its exec_depends."""
    pkg = parse_package(SRC / name / "package.xml")
    declared = {d.name for d in pkg.exec_depends}
    imported = set()
    for path in (SRC / name / name).rglob("*.py"):
        text = path.read_text()
        for other in PACKAGES:
            if other != name and (f"from {other}" in text or f"import {other}" in text):
                imported.add(other)
    assert imported <= declared, f"{name} imports {sorted(imported - declared)} without declaring them"
