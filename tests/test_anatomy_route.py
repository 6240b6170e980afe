"""Routes through lumens: closed forms on tubes, centreline following in the shipped phantoms, errors.

Centreline deviation is measured as the distance from each route point to the nearest centreline
segment of any branch, over the route points farther than the parent's radius at a joint from every
joint (outside the fillet zones, which reach at most CORNER_ROOM rho tan(theta/2) <= that radius
from the joint along the centreline in the shipped phantoms).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.anatomy import (
    Lumen,
    curved_tube,
    load_lumen,
    route,
    route_path_toml,
    straight_tube,
)
from tentacle_sim.anatomy.phantoms import ARC_STEP
from tentacle_sim.anatomy.route import DEFAULT_SPACING, LEAD_MIN
from tentacle_sim.errors import InputError

ANATOMY = Path(__file__).resolve().parents[1] / "models" / "anatomy"
EXIT = dict(exit_position=[0.0, 0.0, 0.0], exit_direction=[0.0, 0.0, -1.0])


def _angle_deg(a, b) -> float:
    return math.degrees(math.acos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


def _far_from_joints(lumen: Lumen, points: np.ndarray) -> np.ndarray:
    far = np.ones(len(points), bool)
    for b in lumen.branches[1:]:
        far &= np.linalg.norm(points - b.points[0], axis=1) > lumen.branch(b.parent).radii[-1]
    return far


def _check_common(lumen: Lumen, r, exit_position, exit_direction):
    """Start, first piece, spacing, smoothness and staying inside: the invariants of every route."""
    assert np.array_equal(r.points[0], np.asarray(exit_position, float))
    assert _angle_deg(r.points[1] - r.points[0], exit_direction) < 1e-6
    steps = np.linalg.norm(np.diff(r.points, axis=0), axis=1)
    assert steps.max() <= DEFAULT_SPACING * (1 + 1e-9) and steps.min() > 0
    chords = np.diff(r.points, axis=0) / steps[:, None]  # a chord turns by at most kappa x spacing
    turns = np.arccos(np.clip(np.einsum("ij,ij->i", chords[:-1], chords[1:]), -1, 1))
    assert turns.max() <= r.max_curvature * DEFAULT_SPACING + 1e-7
    assert np.all(lumen.clearance(r.points) >= 0)
    assert r.length == pytest.approx(r.arc[-1]) and np.all(np.diff(r.arc) > 0)
    assert r.length >= steps.sum() - 1e-12  # the exact arc length is at least the chords'


def test_straight_tube_route_is_the_axis():
    lumen = Lumen("s", straight_tube())
    r = route(lumen, **EXIT)
    _check_common(lumen, r, **EXIT)
    assert r.length == pytest.approx(0.150, abs=1e-12) and r.branches == ("tube",)
    assert r.max_curvature == 0.0 and r.min_radius == pytest.approx(0.004)
    np.testing.assert_allclose(r.points[:, :2], 0.0, atol=1e-15)
    np.testing.assert_allclose(r.points[-1], [0, 0, -0.150], atol=1e-15)
    assert len(r.points) == 601


def test_curved_tube_route_follows_the_true_arc():
    lumen = Lumen("c", curved_tube())
    R, centre = 0.060, np.array([0.060, 0.0, -0.020])
    r = route(lumen, **EXIT)
    _check_common(lumen, r, **EXIT)
    # distance to the ideal centreline (line, then the exact arc): the chords' sagitta plus the
    # rounding of their corners, which stays on the inside of the arc
    p = r.points
    on_arc = p[:, 2] < -0.020
    ideal = np.where(on_arc, np.abs(np.hypot(p[:, 0] - centre[0], p[:, 2] - centre[2]) - R), np.abs(p[:, 0]))
    sagitta = R * (1 - math.cos(ARC_STEP / 2))
    assert np.all(ideal <= sagitta + 1e-12) and np.all(np.abs(p[:, 1]) < 1e-15)
    # a fillet of tangent length h/2 on chords h = 2 R sin(d/2) turning by d has radius R cos(d/2)
    assert r.max_curvature == pytest.approx(1 / (R * math.cos(ARC_STEP / 2)), rel=1e-9)
    # length: the line, the N chords, less what each fillet (tangent t, turn a) saves, t (2 - a / tan(a/2));
    # the line meets the first chord at a turn of d/2
    n = round(math.pi / 2 / ARC_STEP)
    h = 2 * R * math.sin(ARC_STEP / 2)

    def saved(t, a):
        return t * (2 - a / math.tan(a / 2))

    expected = 0.020 + n * h - saved(h / 2, ARC_STEP / 2) - (n - 1) * saved(h / 2, ARC_STEP)
    assert r.length == pytest.approx(expected, abs=1e-12)
    assert abs(r.length - (0.020 + R * math.pi / 2)) < 0.05e-3  # vs the true arc
    np.testing.assert_allclose(r.points[-1], centre + [0, 0, -R], atol=1e-12)


@pytest.mark.parametrize("name", ["bronchial_tree", "aortic_arch"])
def test_routes_through_the_shipped_phantoms_follow_the_centreline(name):
    lumen = load_lumen(ANATOMY / f"{name}.toml")
    leaves = [b.name for b in lumen.branches if not lumen.children(b.name)]
    assert len(leaves) == (32 if name == "bronchial_tree" else 4)
    worst = 0.0
    for leaf in leaves:
        r = route(lumen, **EXIT, to_branch=leaf)
        _check_common(lumen, r, **EXIT)
        assert r.branches == lumen.path_to(leaf)
        np.testing.assert_allclose(r.points[-1], lumen.branch(leaf).points[-1], atol=1e-12)
        assert r.min_radius == pytest.approx(min(lumen.branch(n).radii.min() for n in r.branches[1:]))
        far = _far_from_joints(lumen, r.points)
        assert far.mean() > 0.5
        worst = max(worst, lumen.distance(r.points[far]).max())
    assert worst <= 0.1e-3


def test_route_to_a_target_ends_at_its_foot():
    lumen = load_lumen(ANATOMY / "bronchial_tree.toml")
    b = lumen.branch("B12")
    u = (b.points[1] - b.points[0]) / b.length
    side = np.cross(u, [0, 1, 0])
    target = b.points[0] + 0.6 * b.length * u + 0.5 * b.radii[0] * side / np.linalg.norm(side)
    r = route(lumen, **EXIT, target=target)
    _check_common(lumen, r, **EXIT)
    np.testing.assert_allclose(r.points[-1], b.points[0] + 0.6 * b.length * u, atol=1e-12)
    assert r.branches == ("trachea", "B1", "B12")


def test_offset_and_tilted_exit_joins_the_centreline():
    lumen = load_lumen(ANATOMY / "bronchial_tree.toml")
    exit_position = [0.002, -0.001, 0.01]
    direction = [math.sin(math.radians(8)), 0.0, -math.cos(math.radians(8))]
    r = route(lumen, exit_position=exit_position, exit_direction=direction, to_branch="B2121")
    _check_common(lumen, r, exit_position, direction)
    lead = max(LEAD_MIN, 4 * math.hypot(0.002, 0.001))
    beyond = (r.arc > 2 * lead) & _far_from_joints(lumen, r.points)  # past the lead-in and its fillet
    assert lumen.distance(r.points[beyond]).max() <= 0.1e-3
    assert r.length == pytest.approx(route(lumen, **EXIT, to_branch="B2121").length + 0.01, abs=1e-3)


def test_min_length_and_path_file():
    lumen = Lumen("c", curved_tube())
    r = route(lumen, **EXIT, min_length=0.100)
    text = route_path_toml(r, "curved")
    table = tomllib.loads(text)
    assert set(table) == {"path"} and set(table["path"]) == {"name", "description", "points"}
    points = np.array(table["path"]["points"])
    assert table["path"]["name"] == "curved" and np.array_equal(points, r.points)
    assert np.linalg.norm(points[0] - EXIT["exit_position"]) <= 1e-6
    assert _angle_deg(points[1] - points[0], EXIT["exit_direction"]) <= 1.0
    with pytest.raises(InputError) as info:
        route(lumen, **EXIT, min_length=0.200)
    assert info.value.key == "min_length" and "200 mm" in info.value.expected
    with pytest.raises(InputError):
        route_path_toml(r, "")


BAD = [  # (keyword arguments over EXIT, key named)
    ({"exit_position": [0.0, 0.0, 0.2]}, "exit_position"),
    ({"exit_position": [0.0, 0.0, math.nan]}, "exit_position"),
    ({"exit_position": [0.0, 0.0, 1.7e308]}, "exit_position"),
    ({"exit_position": [0.0, 0.0]}, "exit_position"),
    ({"exit_direction": [0.0, 0.0, 0.0]}, "exit_direction"),
    ({"exit_direction": [0.0, 0.0, 5e-324], "to_branch": "B1"}, "exit_direction"),  # tiny, but upwards
    ({"exit_direction": [0.0, 0.0, 1.0], "to_branch": "B1"}, "exit_direction"),
    ({"exit_direction": [1.0, 0.0, 0.0], "to_branch": "B1"}, "exit_direction"),
    ({"exit_direction": [0.0, math.inf, 1.0]}, "exit_direction"),
    ({"to_branch": "B9"}, "to_branch"),
    ({"to_branch": 3}, "to_branch"),
    ({}, "to_branch"),
    ({"target": [0.5, 0.0, 0.0]}, "target"),
    ({"target": [0.0, 0.0, 0.05]}, "target"),                      # upstream of the exit
    ({"to_branch": "B1", "target": [0.0, 0.0, -0.01]}, "target"),
    ({"to_branch": "B1", "min_length": 0.2}, "min_length"),
    ({"to_branch": "B1", "min_length": -1.0}, "min_length"),
    ({"to_branch": "B1", "spacing": 0.0}, "spacing"),
    ({"to_branch": "B1", "spacing": 1.7e308}, "spacing"),
]


@pytest.mark.parametrize("kwargs,key", BAD, ids=[repr(k)[:50] for k, _ in BAD])
def test_bad_routes_raise_input_error(kwargs, key):
    lumen = load_lumen(ANATOMY / "bronchial_tree.toml")
    with pytest.raises(InputError) as info:
        route(lumen, **{**EXIT, **kwargs})
    assert info.value.key == key and "\n" not in str(info.value)


def test_a_route_does_not_back_up_into_a_sibling():
    lumen = load_lumen(ANATOMY / "bronchial_tree.toml")
    b1 = lumen.branch("B1")
    inside_b1 = b1.points[0] + 0.7 * (b1.points[1] - b1.points[0])
    with pytest.raises(InputError, match="downstream") as info:
        route(lumen, exit_position=inside_b1, exit_direction=b1.points[1] - b1.points[0], to_branch="B21")
    assert info.value.key == "to_branch"
    r = route(lumen, exit_position=inside_b1, exit_direction=b1.points[1] - b1.points[0], to_branch="B111")
    assert r.branches == ("B1", "B11", "B111")


def test_corner_deviation_widens_fillets_within_the_allowed_cut():
    """With corner_deviation d, each sharp joint's fillet passes at most d inside the corner: the
    route stays within d (plus the sampling sagitta) of the centreline and curves less."""
    from tentacle_sim.anatomy.reader import load_lumen
    from tentacle_sim.anatomy.route import route
    from tentacle_sim.shipped import MODELS_DIR

    lumen = load_lumen(MODELS_DIR / "anatomy" / "bronchial_tree.toml")
    kw = dict(exit_position=np.zeros(3), exit_direction=[0.0, 0.0, -1.0], to_branch="B111")
    sharp = route(lumen, **kw)
    wide = route(lumen, **kw, corner_deviation=1e-3)
    assert wide.max_curvature < 0.5 * sharp.max_curvature
    assert np.max(lumen.distance(wide.points)) <= 1e-3 + 1e-5
    assert np.max(lumen.distance(wide.points)) > 0.5e-3  # the cut is used, not ignored
