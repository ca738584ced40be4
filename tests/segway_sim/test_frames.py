"""The robot's frames from its state, and its URDF: one geometry, the sensor's joint angles, REP 103."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from segway_sim.frames import Geometry, transforms, urdf
from segway_sim.frames_parameters import FramesSettings
from segway_sim.sensor import measurement_matrix


def _rotate(q: tuple[float, float, float, float], v: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.mark.parametrize(("p", "theta"), [(0.0, 0.0), (-1.0, 0.1), (0.7, -0.25)])
def test_the_axle_rolls_with_p_the_body_pitches_with_theta_the_wheels_turn_as_the_encoders_read(p, theta) -> None:  # noqa: ANN001
    g = Geometry()
    base, left, right = transforms(p, theta, g)
    assert (base.parent, base.child, left.parent, left.child, right.child) == (
        "world", "base_link", "base_link", "left_wheel", "right_wheel")
    assert base.translation == (p, 0.0, g.wheel_radius_m)  # the axle, a wheel radius above the ground
    for t in (base, left, right):
        assert math.isclose(sum(c * c for c in t.rotation), 1.0, rel_tol=1e-12)
    # A forward pitch (theta > 0) tilts the body's up axis towards +x (REP 103: x forward, z up).
    up = _rotate(base.rotation, np.array([0.0, 0.0, 1.0]))
    assert up == pytest.approx([math.sin(theta), 0.0, math.cos(theta)], abs=1e-12)
    # Each wheel turns about the axle by what its encoder reads, relative to the body.
    encoder = (measurement_matrix(wheel_radius_m=g.wheel_radius_m, measure_pitch=False) @ [p, 0.0, theta, 0.0])[0]
    for wheel, side in ((left, 1.0), (right, -1.0)):
        assert wheel.translation == (0.0, side * 0.5 * g.track_m, 0.0)
        assert wheel.rotation == pytest.approx((0.0, math.sin(0.5 * encoder), 0.0, math.cos(0.5 * encoder)), abs=1e-12)


def test_rolling_without_slipping_the_wheels_world_angle_is_p_over_r() -> None:
    g = Geometry()
    p, theta = 0.3, 0.2
    base, left, _ = transforms(p, theta, g)
    # Compose world -> base_link -> left_wheel: the angle about y adds up to p / r.
    half = math.atan2(base.rotation[1], base.rotation[3]) + math.atan2(left.rotation[1], left.rotation[3])
    assert 2.0 * half == pytest.approx(p / g.wheel_radius_m)


def test_the_urdf_has_the_frames_the_transforms_name_and_the_same_geometry() -> None:
    g = Geometry(wheel_radius_m=0.25)
    robot = ET.fromstring(urdf(g))
    links = {link.get("name") for link in robot.iter("link")}
    joints = {j.get("name"): j for j in robot.iter("joint")}
    frames = transforms(0.0, 0.0, g)
    assert links == {t.child for t in frames}  # every link is a frame of the tree ('world' is its root)
    for t in frames[1:]:
        joint = joints[f"{t.child}_joint"]
        assert joint.get("type") == "continuous" and joint.find("axis").get("xyz") == "0 1 0"
        assert (joint.find("parent").get("link"), joint.find("child").get("link")) == (t.parent, t.child)
        assert [float(v) for v in joint.find("origin").get("xyz").split()] == list(t.translation)
    radii = {float(c.get("radius")) for link in robot.iter("link") if link.get("name").endswith("_wheel")
             for c in link.iter("cylinder")}
    assert radii == {0.25}


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"rate_hz": 0.5}, "segway_frames.rate_hz must be between 1 and 1000"),
    ({"rate_hz": 5000.0}, "segway_frames.rate_hz must be between 1 and 1000"),
    ({"wheel_radius_m": 0.0}, "segway_frames.wheel_radius_m must be between 0.01 and 2 m"),
    ({"wheel_radius_m": math.nan}, "segway_frames.wheel_radius_m must be between 0.01 and 2 m"),
])
def test_bad_settings_are_refused_naming_the_parameter(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FramesSettings(**kwargs).validate()


def test_the_command_prints_the_urdf_and_refuses_a_bad_radius_in_one_line(capsys) -> None:  # noqa: ANN001
    from segway_sim.frames import main

    assert main([]) == 0
    assert capsys.readouterr().out == urdf()
    with pytest.raises(SystemExit) as info:
        main(["--wheel-radius", "0"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err == "python -m segway_sim.frames: wheel_radius_m must be between 0.01 and 2 m (got 0.0)\n"
