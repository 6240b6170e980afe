"""Desired paths: closed-form composite curves, arc-length polylines, refusals, follow-the-leader error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tentacle_sim.design.model import euler_xyz_to_quat
from tentacle_sim.geometry.path import (
    arc_matched_error,
    check_path_for_insertion,
    load_path,
    parse_path,
)
from tentacle_sim.errors import InputError

DEFAULT_Q = euler_xyz_to_quat(np.radians([180.0, 0.0, 0.0]))  # base +z = world -z, base y = world -y
ORIGIN = np.zeros(3)
TOL = 1e-10


def _parse(table: dict, source: str = "p.toml", position=ORIGIN, quaternion=DEFAULT_Q):
    return parse_path(table, source, base_position=position, base_quaternion=quaternion)


def _load(tmp_path: Path, text: str, name: str = "case.toml", position=ORIGIN, quaternion=DEFAULT_Q):
    file = tmp_path / name
    file.write_text(text, encoding="utf-8")
    return load_path(file, base_position=position, base_quaternion=quaternion)


def _refused(tmp_path: Path, text: str, key: str, *fragments: str, name: str = "bad.toml") -> InputError:
    with pytest.raises(InputError) as info:
        _load(tmp_path, text, name)
    err = info.value
    assert err.key == key
    assert name in str(err)
    for fragment in fragments:
        assert fragment in str(err)
    return err


J_CURVE = """
[path]
name = "j_curve"
description = "line then arc"
[[segment]]
kind = "line"
length = 0.010
[[segment]]
kind = "arc"
length = 0.030
radius = 0.025
plane_deg = 0.0
"""


def test_j_curve_closed_form(tmp_path):
    path = _load(tmp_path, J_CURVE)
    assert path.name == "j_curve" and path.description == "line then arc"
    assert path.length == pytest.approx(0.040, abs=1e-15)
    theta, r = 0.030 / 0.025, 0.025
    end = np.array([r * (1 - math.cos(theta)), 0.0, -0.010 - r * math.sin(theta)])
    end_tangent = np.array([math.sin(theta), 0.0, -math.cos(theta)])
    np.testing.assert_allclose(path.points([0.040])[0], end, atol=TOL)
    np.testing.assert_allclose(path.tangents([0.040])[0], end_tangent, atol=TOL)
    np.testing.assert_allclose(path.points([0.0])[0], ORIGIN, atol=TOL)
    np.testing.assert_allclose(path.tangents([0.0])[0], [0, 0, -1], atol=TOL)
    np.testing.assert_allclose(path.points([0.004])[0], [0, 0, -0.004], atol=TOL)
    # points along the arc are R from its centre, at angle u/R
    sigma = np.linspace(0.010, 0.040, 17)
    pts = path.points(sigma)
    centre = np.array([r, 0.0, -0.010])
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), r, atol=TOL)
    ang = (sigma - 0.010) / r
    expected = np.stack([r * (1 - np.cos(ang)), np.zeros_like(ang), -0.010 - r * np.sin(ang)], axis=1)
    np.testing.assert_allclose(pts, expected, atol=TOL)
    assert len(path.pieces) == 2 and path.polyline is None


def test_default_name_is_file_stem(tmp_path):
    path = _load(tmp_path, '[[segment]]\nkind = "line"\nlength = 0.01\n', name="straight.toml")
    assert path.name == "straight" and path.source.endswith("straight.toml")


def test_plane_90_bends_towards_base_d2():
    seg = [{"kind": "arc", "length": 0.02, "radius": 0.02, "plane_deg": 90.0}]
    path = _parse({"segment": seg})
    theta, r = 1.0, 0.02
    # base d2 = world -y for the default base
    np.testing.assert_allclose(path.points([0.02])[0], [0, -r * (1 - math.cos(theta)), -r * math.sin(theta)],
                               atol=TOL)
    np.testing.assert_allclose(path.tangents([0.02])[0], [0, -math.sin(theta), -math.cos(theta)], atol=TOL)


def _local_arc(length, radius, plane_deg):
    """End point and rotation of an arc in its start frame (body-fixed composition)."""
    theta, phi = length / radius, math.radians(plane_deg)
    n = np.array([math.cos(phi), math.sin(phi), 0.0])
    point = radius * math.sin(theta) * np.array([0, 0, 1.0]) + radius * (1 - math.cos(theta)) * n
    rot = Rotation.from_rotvec(np.cross([0, 0, 1.0], n) * theta)
    return point, rot


@pytest.mark.parametrize("quaternion", [DEFAULT_Q, euler_xyz_to_quat(np.radians([20.0, -35.0, 110.0]))])
def test_two_arcs_in_different_planes(quaternion):
    position = np.array([0.003, -0.002, 0.1])
    arcs = [(0.015, 0.02, 30.0), (0.025, 0.012, 120.0)]
    seg = [{"kind": "arc", "length": a, "radius": r, "plane_deg": p} for a, r, p in arcs]
    path = _parse({"segment": seg}, position=position, quaternion=quaternion)
    frame = Rotation.from_quat(quaternion, scalar_first=True)
    point = position.copy()
    for arc in arcs:
        local_point, local_rot = _local_arc(*arc)
        point = point + frame.apply(local_point)
        frame = frame * local_rot
    end = path.length
    assert end == pytest.approx(0.040, abs=1e-15)
    np.testing.assert_allclose(path.points([end])[0], point, atol=TOL)
    np.testing.assert_allclose(path.tangents([end])[0], frame.apply([0, 0, 1.0]), atol=TOL)
    # genuinely 3D: the end is out of the first bend plane
    first_b = Rotation.from_quat(quaternion, scalar_first=True).apply(np.cross([0, 0, 1.0], _n(30.0)))
    assert abs(np.dot(point - position, first_b)) > 1e-3


def _n(plane_deg):
    phi = math.radians(plane_deg)
    return np.array([math.cos(phi), math.sin(phi), 0.0])


def test_tangents_unit_and_finite_difference(tmp_path):
    path = _load(tmp_path, J_CURVE + '[[segment]]\nkind = "arc"\nlength = 0.02\nradius = 0.01\nplane_deg = 60\n')
    sigma = np.linspace(0.001, path.length - 0.001, 41)
    tangents = path.tangents(sigma)
    np.testing.assert_allclose(np.linalg.norm(tangents, axis=1), 1.0, atol=TOL)
    h = 1e-6
    fd = (path.points(sigma + h) - path.points(sigma - h)) / (2 * h)
    np.testing.assert_allclose(fd, tangents, atol=1e-6)


def test_polyline_interpolation_non_default_base():
    position = np.array([0.01, 0.02, 0.03])
    quaternion = Rotation.from_euler("y", 90, degrees=True).as_quat(scalar_first=True)  # base +z = world +x
    pts = [[0.01, 0.02, 0.03], [0.02, 0.02, 0.03], [0.02, 0.05, 0.03]]
    path = _parse({"path": {"points": pts}}, position=position, quaternion=quaternion)
    assert path.pieces == () and path.polyline.shape == (3, 3)
    assert path.length == pytest.approx(0.04, abs=1e-15)
    got = path.points([0.0, 0.005, 0.01, 0.025, 0.04])
    want = [[0.01, 0.02, 0.03], [0.015, 0.02, 0.03], [0.02, 0.02, 0.03], [0.02, 0.035, 0.03], [0.02, 0.05, 0.03]]
    np.testing.assert_allclose(got, want, atol=TOL)
    np.testing.assert_allclose(path.tangents([0.005, 0.025, 0.04]), [[1, 0, 0], [0, 1, 0], [0, 1, 0]], atol=TOL)


def test_sigma_range_and_sample(tmp_path):
    path = _load(tmp_path, J_CURVE)
    np.testing.assert_allclose(path.points([path.length * (1 + 1e-13)]), path.points([path.length]), atol=0)
    np.testing.assert_allclose(path.points([-1e-16]), [ORIGIN], atol=0)
    for bad in ([-1e-6], [path.length + 1e-6], [math.nan]):
        with pytest.raises(ValueError):
            path.points(bad)
    samples = path.sample(0.003)
    np.testing.assert_allclose(samples[0], ORIGIN, atol=TOL)
    np.testing.assert_allclose(samples[-1], path.points([path.length])[0], atol=TOL)
    assert len(samples) >= 14
    assert np.all(np.linalg.norm(np.diff(samples, axis=0), axis=1) <= 0.003 + 1e-15)
    with pytest.raises(ValueError):
        path.sample(0.0)
    poly = _parse({"path": {"points": [[0, 0, 0], [0, 0, -0.01], [0.007, 0, -0.01]]}})
    assert any(np.allclose(s, [0, 0, -0.01], atol=TOL) for s in poly.sample(0.004))


def test_refuses_polyline_not_at_exit(tmp_path):
    _refused(tmp_path, "[path]\npoints = [[0.001, 0, 0], [0.001, 0, -0.01]]\n", "path.points[0]",
             "exit position", "0.001")


def test_refuses_polyline_wrong_direction(tmp_path):
    err = _refused(tmp_path, "[path]\npoints = [[0, 0, 0], [0.001, 0, -0.01]]\n", "path.points[1]",
                   "base axis", "deg off the axis")
    assert "[0.0, 0.0, -1.0]" in str(err)
    # within 1 degree is accepted
    _parse({"path": {"points": [[0, 0, 0], [math.tan(math.radians(0.9)) * 0.01, 0, -0.01]]}})


def test_refuses_non_finite(tmp_path):
    _refused(tmp_path, "[path]\npoints = [[0, 0, 0], [0, 0, nan]]\n", "path.points[1][2]")
    _refused(tmp_path, '[[segment]]\nkind = "line"\nlength = inf\n', "segment[0].length")
    with pytest.raises(InputError) as info:
        _parse({"path": {"points": [[0, 0, 0], [0, float("nan"), -0.01]]}}, source="dict.toml")
    assert info.value.key == "path.points[1][1]" and "dict.toml" in str(info.value)
    with pytest.raises(InputError) as info:
        _parse({"segment": [{"kind": "arc", "length": 0.01, "radius": 0.02, "plane_deg": float("inf")}]})
    assert info.value.key == "segment[0].plane_deg"


def test_refuses_path_too_short_for_insertion(tmp_path):
    path = _load(tmp_path, J_CURVE)
    check_path_for_insertion(path, 0.040, "scenario.toml")
    check_path_for_insertion(path, 0.040 * (1 + 1e-13), "scenario.toml")
    with pytest.raises(InputError):  # beyond the slack that `points` accepts: refused, never a crash later
        check_path_for_insertion(path, 0.040 * (1 + 1e-10), "scenario.toml")
    with pytest.raises(InputError) as info:
        check_path_for_insertion(path, 0.050, "scenario.toml")
    err = info.value
    assert err.key == "path" and "scenario.toml" in str(err)
    assert "50 mm" in str(err) and "40 mm" in str(err) and "case.toml" in str(err)


def test_refuses_both_points_and_segments(tmp_path):
    text = '[path]\npoints = [[0, 0, 0], [0, 0, -0.01]]\n[[segment]]\nkind = "line"\nlength = 0.01\n'
    _refused(tmp_path, text, "path.points", "either points or [[segment]], not both")


def test_refuses_neither(tmp_path):
    _refused(tmp_path, '[path]\nname = "empty"\n', "path")


def test_refuses_unknown_kind(tmp_path):
    _refused(tmp_path, '[[segment]]\nkind = "helix"\nlength = 0.01\n', "segment[0].kind", '"line"', '"arc"',
             "helix")


def test_refuses_bad_lengths_and_radii(tmp_path):
    text = '[[segment]]\nkind = "line"\nlength = 0.01\n[[segment]]\nkind = "arc"\nlength = 0.01\nradius = -0.02\n'
    _refused(tmp_path, text, "segment[1].radius", "positive")
    _refused(tmp_path, '[[segment]]\nkind = "line"\nlength = 0\n', "segment[0].length", "positive")
    _refused(tmp_path, '[[segment]]\nkind = "arc"\nlength = 0.01\n', "segment[0].radius", "missing")


def test_refuses_single_point_and_duplicates(tmp_path):
    _refused(tmp_path, "[path]\npoints = [[0, 0, 0]]\n", "path.points", "2 to 100000 rows")
    _refused(tmp_path, "[path]\npoints = [[0, 0, 0], [0, 0, -0.01], [0, 0, -0.01]]\n", "path.points[2]",
             "zero-length")
    _refused(tmp_path, "[path]\npoints = [[0, 0, 0], [0, 0]]\n", "path.points[1]", "3 numbers")


def test_refuses_unknown_keys(tmp_path):
    _refused(tmp_path, '[[segment]]\nkind = "line"\nlength = 0.01\nradius = 0.02\n', "segment[0].radius",
             "one of the keys")
    _refused(tmp_path, '[path]\nnmae = "x"\n', "path.nmae")
    _refused(tmp_path, '[paths]\nname = "x"\n', "paths")


def test_arc_matched_error(tmp_path):
    path = _load(tmp_path, J_CURVE)
    sigma = np.linspace(0.0, 0.040, 9)
    offset = np.array([0.0003, -0.0004, 0.0])  # |offset| = 0.5 mm
    worst, rms = arc_matched_error(path.points(sigma) + offset, path, sigma)
    assert worst == pytest.approx(5e-4, abs=1e-15) and rms == pytest.approx(5e-4, abs=1e-15)
    body = path.points(sigma)
    body[3] += [0.0, 0.0, 0.002]
    worst, rms = arc_matched_error(body, path, sigma)
    assert worst == pytest.approx(0.002, abs=1e-15)
    assert rms == pytest.approx(0.002 / 3.0, abs=1e-15)  # sqrt(0.002**2 / 9)
    with pytest.raises(ValueError):
        arc_matched_error(body[:3], path, sigma)
